"""Centroidal angular momentum task: damp the whole body's spin about its CoM (3 rows).

The Stage-1 and Stage-2 plans are point masses: they plan the CoM and the forces on it,
and nothing in them keeps the body from rotating about the CoM. The QP may meet a
planned CoM acceleration by spinning the upper body (a hip strategy), and after a push
toward the wall the trunk then rolls into it while the CoM stands. This task asks for
``kdot_G = -kd k_G``, with ``k_G`` the centroidal angular momentum (kg m^2/s, world):
the whole body's rotation about its CoM is damped toward zero, as in momentum-based
humanoid balance control.

Rows, per kilogram of the robot (so the weight reads like the CoM task's, m/s^2 per m):
``(1/m) A_G vdot + (1/m) Adot_G v ~= -(kd/m) k_G``. Both come from the floating base's
rows of the equations of motion the controller already has: those rows,
``M_b vdot + (C v - tau_g)_b``, are the net contact wrench on the robot about the pelvis
origin ``P`` in world (torque; force), the torque of gravity about the CoM ``G`` is
zero, and the rate of the angular momentum about ``G`` is the torque of every external
force about ``G``:

    kdot_G = [I, -skew(p_G - p_P)] (M_b vdot + (C v - tau_g)_b),

so ``A_G = [I, -skew(p_G - p_P)] M_b`` and ``k_G = A_G v``. This holds when the robot is
the whole tree under a quaternion floating pelvis (the kinematics' centroidal shortcut,
checked when the controller is built); the task refuses any other model.

Ours, off by default (the paper's controller has no momentum task).
"""

import dataclasses
import typing

import numpy as np

from drake_handmpc.core.checks import flag, nonnegative, positive
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.whole_body.tasks.base import Task, TaskConfig


def centroid_transform(p_com, p_pelvis) -> np.ndarray:
    """(3, 6) ``[I, -skew(p_com - p_pelvis)]``: takes a wrench ``[torque; force]`` about
    the pelvis origin to its torque about the CoM (m, world)."""
    rx, ry, rz = (p_com - p_pelvis).tolist()
    return np.array([[1.0, 0.0, 0.0, 0.0, rz, -ry],
                     [0.0, 1.0, 0.0, -rz, 0.0, rx],
                     [0.0, 0.0, 1.0, ry, -rx, 0.0]])


class AngularMomentumTask(Task):
    """``(A_G vdot + Adot_G v) / m ~= -kd k_G / m``, m^2/s^2 (per kg), world."""

    num_rows = 3

    def __init__(self, name, config: "AngularMomentumTaskConfig", model):
        self.name = name
        self.weight = config.weight
        self.kd = config.kd
        self.enabled = config.enabled
        self.with_hand_only = config.with_hand_only
        self.disturbance_momentum = config.disturbance_momentum
        frames = model.frames
        if self.enabled and not frames.centroidal_shortcut:
            raise ConfigError(
                f"whole_body.{name} needs the humanoid to be the whole tree under a "
                "quaternion floating pelvis (its rows are the pelvis' rows of M and C v)")
        self._inverse_mass = 1.0 / frames.total_mass
        self._base_rows = self._pelvis_position = None
        if self.enabled:
            # The shortcut's pelvis velocities: [w_WP (3), v_WP (3)], consecutive.
            rotation = int(frames.base_rotation_v_index[0])
            self._base_rows = slice(rotation, rotation + 6)
            pelvis = model.plant.GetBodyByName("pelvis", frames.model_instance)
            # The floating joint's positions: [quaternion (4), position of P in W (3)].
            position = pelvis.floating_positions_start() + 4
            self._pelvis_position = slice(position, position + 3)

    def active(self, refs):
        if not self.enabled:
            return False
        return self._full(refs) or self.disturbance_momentum > 0.0

    def _full(self, refs) -> bool:
        """Whether the task acts at its full weight this tick (no momentum ramp)."""
        return not self.with_hand_only or refs.hand_tracking or refs.hand_in_contact

    def ramp(self, momentum_per_kg: float) -> float:
        """The rows' factor off the hand: 0 up to ``disturbance_momentum`` (m^2/s per
        kg), rising linearly to 1 at twice it."""
        return min(max(momentum_per_kg / self.disturbance_momentum - 1.0, 0.0), 1.0)

    def _transform(self, kin) -> np.ndarray:
        return centroid_transform(kin.p_WCcm, kin.q[self._pelvis_position])

    def momentum(self, kin) -> np.ndarray:
        """(3,) centroidal angular momentum ``k_G = A_G v`` at the tick's state, kg m^2/s."""
        return self._momentum(self._transform(kin), kin)

    def _momentum(self, X, kin) -> np.ndarray:
        # X (M_b v): the 6-row product first, without forming the 3 x nv A_G.
        return X @ (kin.M[self._base_rows] @ kin.v)

    def fill(self, kin, refs, rows, start):
        stop = start + 3
        X = self._transform(kin)
        base = self._base_rows
        full = self._full(refs)
        if not full and self.ramp(
                float(np.linalg.norm(self._momentum(X, kin))) * self._inverse_mass) == 0.0:
            # Off the hand below the ramp (most ticks): zero rows, without the 3 x nv A_G.
            rows.J[start:stop] = 0.0
            rows.jdv[start:stop] = 0.0
            rows.a_des[start:stop] = 0.0
            return
        J = rows.J[start:stop]
        np.matmul(X, kin.M[base], out=J)  # A_G
        J *= self._inverse_mass
        # bias = C v - tau_g + d v: the free pelvis has no damping, and tau_g no torque
        # about the CoM, so these rows are Adot_G v.
        rows.jdv[start:stop] = (X @ kin.bias[base]) * self._inverse_mass
        k_per_kg = J @ kin.v
        rows.a_des[start:stop] = k_per_kg * -self.kd
        if not full:
            # Only the disturbance trigger is on: scale the rows (the weight by its square).
            scale = self.ramp(float(np.linalg.norm(k_per_kg)))
            J *= scale
            rows.jdv[start:stop] *= scale
            rows.a_des[start:stop] *= scale

    def measure(self, plant, plant_context, refs):
        raise NotImplementedError(
            "the angular momentum is not the rate of a pose: its rows are checked against "
            "Drake's spatial momentum about the CoM")


@dataclasses.dataclass
class AngularMomentumTaskConfig(TaskConfig):
    """Switch, weight and damping (1/s) of the centroidal angular momentum task (ours).

    Off by default. There is no stiffness: the task damps the momentum toward zero and
    holds no angle (the torso and pelvis tasks hold the orientations). Measured on one
    push-sweep cell (0 steps, phase 0.2, 210 N; the default falls at 2.19 s), with the
    task on every tick: at weights 1, 100 and 1000 the robot fell at 2.19-2.25 s, at 3000
    at 2.17 s, at 30000 at 3.37 s after 13 failed QPs, and at 10000 it recovered within
    the contact's limits. On every tick at 10000 the walk itself breaks the limits: at
    the zero-step wall, without the hand, Stage 1 on the real foot and no push, an arm
    went 3.3 cm into the wall, and all five zero-step no-hand cases of a sweep failed
    their limits at 0 N. So by default it acts only while the hand is in play.

    ``disturbance_momentum`` (m^2/s per kg, 0: off) lets it act off the hand too, for a
    robot without one: its rows are scaled by a ramp from 0 at that momentum to 1 at
    twice it, so it acts only once a push has set the body spinning. Walking in place at
    the zero-step wall (no hand, Stage 1 on the real foot) the momentum per kg stays under
    0.027 m^2/s; a 90 N push for 0.1 s toward the wall at phase 0.2 raises it to 0.058
    within 0.5 s, a 120 N one (which falls) to 0.089.
    """

    task: typing.ClassVar[type] = AngularMomentumTask

    enabled: bool = flag(False)
    # Only while the hand reaches, holds or releases (the palm task is on or the hand is
    # in contact); False: every tick, walking included.
    with_hand_only: bool = flag(True)
    weight: float = positive(10000.0)
    kd: float = nonnegative(10.0)
    # Off the hand, act from this centroidal angular momentum per kg (m^2/s), at the full
    # weight from twice it; 0: never off the hand.
    disturbance_momentum: float = nonnegative(0.0)
