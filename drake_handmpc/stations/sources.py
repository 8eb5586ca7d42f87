"""Small LeafSystems the humanoid station needs around its plant.

- :class:`PushForceSource`: the push (both stations), a force vector and, on the
  humanoid, an ExternallyAppliedSpatialForce on one body.
- :class:`ComStateEstimator`: the CoM position and velocity from the plant state.
- :class:`FallMonitor`: the signals of the fall definition (:mod:`.falls`).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_handmpc.core.scratch import declare_plant_context_scratch
from drake_handmpc.core.validation import require_finite_array, require_nonnegative
from drake_handmpc.stations.falls import fall_body_code, forbidden_contact_bodies


class PushForceSource(LeafSystem):
    """The push of a scenario: a constant force over ``[start_s, start_s + duration_s)``,
    zero outside, the one push source of both stations.

    .. pydrake_system::

        name: PushForceSource
        output_ports:
        - push_force
        - spatial_forces

    Output ``push_force`` (3,): the force in world, N (the reduced plant's CoM input and
    both stations' ``push_force`` export). With ``body``, output ``spatial_forces``: the
    same force as an ExternallyAppliedSpatialForce on that body's point (the humanoid
    plant's applied-force input); without, that port is absent.

    Args:
        force_W: (3,) force in world, in newtons.
        start_s: onset, in seconds. duration_s: length, in seconds (0: no push).
        body: the pushed body (e.g. the humanoid's torso); None: the vector output only.
        p_BoBq_B: (3,) application point in the body frame, in meters (default: the
            body's centre of mass).
    """

    def __init__(self, force_W, start_s: float, duration_s: float, *, body=None,
                 p_BoBq_B=None):
        super().__init__()
        self._force_W = require_finite_array("force_W", force_W, (3,)).copy()
        self._start = require_nonnegative("start_s", start_s)
        self._end = self._start + require_nonnegative("duration_s", duration_s)
        self._force_output = self.DeclareVectorOutputPort(
            "push_force", 3, lambda context, output: output.SetFromVector(
                self.force_at(context.get_time())),
            prerequisites_of_calc={self.time_ticket()})
        self._output = None
        if body is not None:
            if p_BoBq_B is None:
                p_BoBq_B = body.default_com()
            self._p_BoBq_B = require_finite_array("p_BoBq_B", p_BoBq_B, (3,)).copy()
            self._body_index = body.index()
            self._output = self.DeclareAbstractOutputPort(
                "spatial_forces",
                lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
                self._calc,
                prerequisites_of_calc={self.time_ticket()},
            )

    @classmethod
    def from_config(cls, push, **options):
        """The source of a validated :class:`~drake_handmpc.core.config.PushConfig`."""
        return cls(push.force_vector(), push.start_s, push.duration_s, **options)

    def get_push_force_output_port(self):
        return self._force_output

    def get_spatial_forces_output_port(self):
        return self._output

    def force_at(self, time_s: float) -> np.ndarray:
        """The push force (3,) in world at ``time_s``, in newtons."""
        return self._force_W if self._start <= time_s < self._end else np.zeros(3)

    def _calc(self, context, output):
        applied = ExternallyAppliedSpatialForce()
        applied.body_index = self._body_index
        applied.p_BoBq_B = self._p_BoBq_B
        applied.F_Bq_W = SpatialForce(np.zeros(3), self.force_at(context.get_time()))
        output.set_value([applied])


class ComStateEstimator(LeafSystem):
    """The CoM state [p_WCcm; v_WCcm] (6: m, m/s, world) of the whole plant from its state.

    .. pydrake_system::

        name: ComStateEstimator
        input_ports:
        - robot_state
        output_ports:
        - com_state
    """

    def __init__(self, plant, model_instances=None):
        super().__init__()
        self._plant = plant
        self._instances = list(model_instances) if model_instances is not None else None
        self._state_port = self.DeclareVectorInputPort(
            "robot_state", plant.num_positions() + plant.num_velocities()
        )
        self._scratch = declare_plant_context_scratch(self, plant)
        self._output = self.DeclareVectorOutputPort(
            "com_state", 6, self._calc, prerequisites_of_calc={self._state_port.ticket()}
        )

    def get_robot_state_input_port(self):
        return self._state_port

    def get_com_state_output_port(self):
        return self._output

    def _calc(self, context, output: BasicVector):
        scratch = self._scratch.get_mutable_cache_entry_value(context)
        plant_context = scratch.GetMutableValueOrThrow()
        x = self._state_port.Eval(context)
        if not np.all(np.isfinite(x)):
            output.SetFromVector(np.zeros(6))
            return
        self._plant.SetPositionsAndVelocities(plant_context, x)
        if self._instances is None:
            p = self._plant.CalcCenterOfMassPositionInWorld(plant_context)
            v = self._plant.CalcCenterOfMassTranslationalVelocityInWorld(plant_context)
        else:
            p = self._plant.CalcCenterOfMassPositionInWorld(plant_context, self._instances)
            v = self._plant.CalcCenterOfMassTranslationalVelocityInWorld(
                plant_context, self._instances
            )
        output.SetFromVector(np.concatenate([p, v]))


class FallMonitor(LeafSystem):
    """The signals of the fall definition (``drake_handmpc.stations.falls``).

    Output ``fall_signals`` (2): the pelvis origin height in meters, and the
    forbidden-contact code of the robot bodies other than the feet and hands in contact
    (``falls.fall_body_code``: 0.0 for none, bit i for ``falls.FALL_BODY_GROUPS[i]``).

    .. pydrake_system::

        name: FallMonitor
        input_ports:
        - body_poses
        - contact_results
        output_ports:
        - fall_signals
    """

    def __init__(self, plant, model_instance, pelvis_body, allowed_bodies):
        super().__init__()
        self._plant = plant
        self._pelvis_index = int(pelvis_body.index())
        self._robot = set(plant.GetBodyIndices(model_instance))
        self._allowed = {body.index() for body in allowed_bodies}
        self._poses_port = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self._contacts_port = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        self._output = self.DeclareVectorOutputPort(
            "fall_signals", 2, self._calc,
            prerequisites_of_calc={self._poses_port.ticket(), self._contacts_port.ticket()},
        )

    def get_body_poses_input_port(self):
        return self._poses_port

    def get_contact_results_input_port(self):
        return self._contacts_port

    def get_fall_signals_output_port(self):
        return self._output

    def _calc(self, context, output):
        poses = self._poses_port.Eval(context)
        height = poses[self._pelvis_index].translation()[2]
        bad = forbidden_contact_bodies(
            self._contacts_port.Eval(context), self._plant, self._robot, self._allowed
        )
        output.SetFromVector([height if np.isfinite(height) else -1.0, fall_body_code(bad)])
