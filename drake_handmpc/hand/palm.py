"""The palm against a surface, computed once for every system of the hand.

The controller moves the palm (the hand sphere's centre); a contact is a surface point
and its outward normal. Three numbers relate the two, and only these functions compute
them:

- :func:`palm_goal`: where the palm goes for a surface point: one hand radius minus a
  press depth out along the normal (a palm exactly one radius out stops the hand just
  short of touching); :func:`surface_point_of_palm` is its inverse;
- :func:`surface_gap`: the hand sphere's gap to the surface plane (< 0: pressed in);
- :func:`is_touch`: a sensed force is the touch only with the palm at the surface
  (sensor bias or noise alone is not a touch).

:class:`PalmAndShoulder` measures the palm and shoulder points from the plant state
(the humanoid station's hand kinematics, which the hand planner reads).

Units: m, N; world frame.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_handmpc.core.scratch import declare_plant_context_scratch


def palm_goal(surface_point_W, normal_W, hand_radius_m: float,
              press_depth_m: float) -> np.ndarray:
    """The palm target (3,) for ``surface_point_W``: ``hand_radius_m - press_depth_m``
    out along the unit ``normal_W``, m, world."""
    return np.asarray(surface_point_W, dtype=float) + (hand_radius_m - press_depth_m) * \
        np.asarray(normal_W, dtype=float)


def surface_point_of_palm(p_palm_W, normal_W, hand_radius_m: float,
                          press_depth_m: float) -> np.ndarray:
    """The surface point (3,) whose :func:`palm_goal` is ``p_palm_W``, m, world (its
    inverse: a commander that plans a palm path sends its points this way)."""
    return np.asarray(p_palm_W, dtype=float) - (hand_radius_m - press_depth_m) * \
        np.asarray(normal_W, dtype=float)


def surface_gap(p_palm_W, surface_point_W, normal_W, hand_radius_m: float) -> float:
    """The hand sphere's gap (m) to the plane through ``surface_point_W`` with the unit
    outward ``normal_W`` (< 0: pressed in)."""
    return float(np.asarray(normal_W) @ (np.asarray(p_palm_W) - surface_point_W)) \
        - hand_radius_m


def is_touch(normal_force_n: float, gap_m: float, touch_force_n: float,
             touch_gap_m: float) -> bool:
    """True when the sensed force along the normal (N, pushing the hand out) reaches
    ``touch_force_n`` with the hand sphere within ``touch_gap_m`` of the surface."""
    return normal_force_n >= touch_force_n and gap_m <= touch_gap_m


class PalmAndShoulder(LeafSystem):
    """The palm and shoulder points (3,) m, world, of the plant state.

    .. pydrake_system::

        name: PalmAndShoulder
        input_ports:
        - robot_state
        output_ports:
        - hand_position
        - shoulder_position

    A non-finite state reads as the origin.

    Args:
        plant: the MultibodyPlant. palm_frame, shoulder_frame: frames of the hand used.
    """

    def __init__(self, plant, palm_frame, shoulder_frame):
        super().__init__()
        self._plant = plant
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("robot_state", nx)
        self._scratch = declare_plant_context_scratch(self, plant)
        state_only = {self._state_port.ticket()}
        for name, frame in (("hand_position", palm_frame),
                            ("shoulder_position", shoulder_frame)):
            self.DeclareVectorOutputPort(
                name, 3, lambda c, o, frame=frame: o.SetFromVector(self._point(c, frame)),
                prerequisites_of_calc=state_only)

    def get_robot_state_input_port(self):
        return self._state_port

    def _point(self, context, frame) -> np.ndarray:
        x = self._state_port.Eval(context)
        if not np.all(np.isfinite(x)):
            return np.zeros(3)
        scratch = self._scratch.get_mutable_cache_entry_value(context)
        plant_context = scratch.GetMutableValueOrThrow()
        self._plant.SetPositionsAndVelocities(plant_context, x)
        return frame.CalcPoseInWorld(plant_context).translation().copy()
