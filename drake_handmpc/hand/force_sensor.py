"""A simulated wrist force sensor: the contact force on the hand, with noise and bias."""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_array,
    require_nonnegative,
    require_nonnegative_int,
    require_positive,
)


def hand_contact_force(contact_results: ContactResults, body_index, geometry_ids) -> np.ndarray:
    """Sum of the contact forces ON one body, in world, in newtons (3,).

    Args:
        contact_results: the plant's ContactResults.
        body_index: BodyIndex of the body (the hand).
        geometry_ids: the body's collision GeometryIds (for hydroelastic contacts).

    Point contacts report f_Bc_W, the force on body B; a contact where the body is A
    contributes the opposite. Hydroelastic contacts report the spatial force on the body
    of geometry M; its translational part is the total force, whatever the point.
    """
    force, _ = _point_pair_force_and_slip(contact_results, body_index)
    return force + _hydroelastic_force(contact_results, geometry_ids)


def _point_pair_force_and_slip(contact_results: ContactResults, body_index):
    """The point-contact part of :func:`hand_contact_force` (3,), N, and the largest
    finite slip speed of those contacts, m/s (0 without any)."""
    force = None
    speed = 0.0
    for index in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(index)
        # Most contacts are the feet's: one index comparison each rejects them.
        if info.bodyB_index() == body_index:
            sign = 1.0
        elif info.bodyA_index() == body_index:
            sign = -1.0
        else:
            continue
        contribution = sign * info.contact_force()
        force = contribution if force is None else force + contribution
        slip = float(info.slip_speed())
        if math.isfinite(slip):
            speed = max(speed, slip)
    return (np.zeros(3) if force is None else force), speed


def _hydroelastic_force(contact_results: ContactResults, geometry_ids) -> np.ndarray:
    """The hydroelastic part of :func:`hand_contact_force` (3,), N."""
    force = np.zeros(3)
    for index in range(contact_results.num_hydroelastic_contacts()):
        info = contact_results.hydroelastic_contact_info(index)
        surface = info.contact_surface()
        f_Ac_W = info.F_Ac_W().translational()
        if surface.id_M() in geometry_ids:
            force += f_Ac_W
        elif surface.id_N() in geometry_ids:
            force -= f_Ac_W
    return force


class HandForceSensor(LeafSystem):
    """The net contact force the environment applies ON a hand body, as a wrist sensor sees it.

    ``hand_force_true`` sums the plant's contact results on the hand (world frame, N).
    ``hand_force_measured`` adds a constant bias and, if ``noise_std_n > 0``, zero-mean
    Gaussian noise that is redrawn every ``sample_period_s`` and held in between. The draw
    at sample k comes from a Philox generator keyed by ``(random_seed, k)``, so a run is
    deterministic per seed and independent of how often the output is evaluated.
    ``hand_touches`` counts the hand's touches at every sample from the true force (a
    touch begins at ``TOUCH_ON_N`` and ends below ``TOUCH_OFF_N``, N).

    .. pydrake_system::

        name: HandForceSensor
        input_ports:
        - contact_results
        output_ports:
        - hand_force_measured
        - hand_force_true
        - hand_slip_speed
        - hand_touches

    Args:
        plant: the finalized MultibodyPlant whose ``contact_results`` output feeds this.
        hand_body: the hand body (a ``Body`` of ``plant``).
        noise_std_n: noise standard deviation per axis, in newtons (>= 0).
        bias_n: constant bias (3,) in world, in newtons.
        random_seed: non-negative integer seed of the noise.
        sample_period_s: noise redraw period, in seconds (> 0; the controller period).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        hand_body,
        noise_std_n: float = 0.0,
        bias_n=(0.0, 0.0, 0.0),
        random_seed: int = 0,
        sample_period_s: float = 0.001,
    ):
        super().__init__()
        if not plant.is_finalized():
            raise ConfigError("HandForceSensor: plant must be finalized")
        self._noise_std = require_nonnegative("noise_std_n", noise_std_n)
        self._bias = require_finite_array("bias_n", bias_n, (3,)).copy()
        self._seed = require_nonnegative_int("random_seed", random_seed)
        self._period = require_positive("sample_period_s", sample_period_s)
        self._body_index = hand_body.index()
        self._geometry_ids = frozenset(plant.GetCollisionGeometriesForBody(hand_body))
        if not self._geometry_ids:
            raise ConfigError(f"HandForceSensor: body {hand_body.name()!r} has no collision")

        self._contact_results_port = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        # Discrete state: [noise_x, noise_y, noise_z, sample_count].
        self._noise_state = self.DeclareDiscreteState(4)
        if self._noise_std > 0.0:
            self.DeclarePeriodicDiscreteUpdateEvent(
                period_sec=self._period, offset_sec=0.0, update=self._draw_noise
            )
        # Touches of the hand, counted at every sample from the true force: [touching
        # (0/1), touches so far]. A touch starts when the force norm reaches TOUCH_ON_N
        # and ends when it falls below TOUCH_OFF_N (a bounce is a new touch).
        self._touch_state = self.DeclareDiscreteState(2)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=0.0, update=self._count_touches)
        inputs = {self._contact_results_port.ticket()}
        self._hand_contact = self.DeclareCacheEntry(
            description="hand_contact",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(4)),
                calc=self._calc_hand_contact,
            ),
            prerequisites_of_calc=inputs,
        )
        self._measured_port = self.DeclareVectorOutputPort(
            "hand_force_measured", 3, self._calc_measured,
            prerequisites_of_calc=inputs | {self.discrete_state_ticket(self._noise_state)},
        )
        self._true_port = self.DeclareVectorOutputPort(
            "hand_force_true", 3, self._calc_true, prerequisites_of_calc=inputs
        )
        # The largest slip speed (m/s) of the hand's point contacts, as the plant's contact
        # results report it (0 without point contact on the hand).
        self._slip_port = self.DeclareVectorOutputPort(
            "hand_slip_speed", 1, self._calc_slip, prerequisites_of_calc=inputs
        )

        self._touches_port = self.DeclareVectorOutputPort(
            "hand_touches", 1,
            lambda c, o: o.SetAtIndex(0, c.get_discrete_state(self._touch_state).get_value()[1]),
            prerequisites_of_calc={self.discrete_state_ticket(self._touch_state)})

    TOUCH_ON_N = 1.0
    TOUCH_OFF_N = 0.1

    def get_hand_touches_output_port(self):
        """(1,) how many touches the hand has made so far (from the true force)."""
        return self._touches_port

    def _count_touches(self, context, discrete_state):
        # Every control period: scalar arithmetic, and the state is written only when
        # it changes (Drake hands the update the current state already).
        touching, count = context.get_discrete_state(self._touch_state).get_value().tolist()
        fx, fy, fz = self._true_force(context).tolist()
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        if touching < 0.5 and norm >= self.TOUCH_ON_N:
            discrete_state.get_mutable_vector(self._touch_state).SetFromVector(
                [1.0, count + 1.0])
        elif touching > 0.5 and norm < self.TOUCH_OFF_N:
            discrete_state.get_mutable_vector(self._touch_state).SetAtIndex(0, 0.0)

    def get_contact_results_input_port(self):
        return self._contact_results_port

    def get_hand_force_measured_output_port(self):
        return self._measured_port

    def get_hand_force_true_output_port(self):
        return self._true_port

    def get_hand_slip_speed_output_port(self):
        return self._slip_port

    def _calc_hand_contact(self, context, value) -> None:
        """One pass over the contact results: ``[force ON the hand (3), N; largest slip
        speed of its point contacts, m/s]`` (the three outputs share it)."""
        results = self._contact_results_port.Eval(context)
        force, speed = _point_pair_force_and_slip(results, self._body_index)
        if results.num_hydroelastic_contacts():
            force = force + _hydroelastic_force(results, self._geometry_ids)
        fx, fy, fz = force.tolist()
        # Contact forces come out of the plant's solver; never pass a NaN downstream.
        if not (math.isfinite(fx) and math.isfinite(fy) and math.isfinite(fz)):
            fx = fy = fz = 0.0
        # In place: the cache entry's own array (every step, on every humanoid run).
        value.get_mutable_value()[:] = (fx, fy, fz, speed)

    def _calc_slip(self, context, output: BasicVector):
        output.SetAtIndex(0, float(self._hand_contact.Eval(context)[3]))

    def noise_sample(self, sample: int) -> np.ndarray:
        """The noise (3,) in newtons drawn at sample ``sample`` (a pure function)."""
        generator = np.random.Generator(np.random.Philox(key=self._seed, counter=sample))
        return self._noise_std * generator.standard_normal(3)

    def _draw_noise(self, context, discrete_state):
        old = context.get_discrete_state(self._noise_state).get_value()
        sample = int(old[3])
        new = discrete_state.get_mutable_vector(self._noise_state)
        new.SetAtIndex(3, sample + 1)
        values = self.noise_sample(sample)
        for axis in range(3):
            new.SetAtIndex(axis, values[axis])

    def _true_force(self, context) -> np.ndarray:
        return self._hand_contact.Eval(context)[:3]

    def _calc_true(self, context, output: BasicVector):
        output.SetFromVector(self._true_force(context))

    def _calc_measured(self, context, output: BasicVector):
        noise = context.get_discrete_state(self._noise_state).get_value()[:3]
        output.SetFromVector(self._true_force(context) + self._bias + noise)
