"""Which soles carry the robot now, and where the swing sole goes (from the footstep plan)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

LEFT, RIGHT = 0, 1
SIDE_INDEX = {"left": LEFT, "right": RIGHT}


@dataclasses.dataclass(frozen=True)
class SupportPhase:
    """Which soles are in stance now and, in single support, where the swing goes.

    Attributes:
        stance: (left, right) in contact.
        swing_foot: LEFT, RIGHT or None in double support.
        touchdown_xy: (2,) swing target (sole centre), m, or None.
        touchdown_yaw: swing target heading, rad.
        liftoff_time_s, touchdown_time_s: swing interval, s.
    """

    stance: tuple[bool, bool]
    swing_foot: int | None = None
    touchdown_xy: np.ndarray | None = None
    touchdown_yaw: float = 0.0
    liftoff_time_s: float = 0.0
    touchdown_time_s: float = 0.0


DOUBLE_SUPPORT = SupportPhase(stance=(True, True))


def support_phase_from_plan(plan) -> SupportPhase:
    """The support phase from a ``walking.plan.FootstepPlan`` (or None: double support).

    Single support needs a next footstep and a positive swing duration; anything else is
    treated as double support (the safe choice). Footsteps keep zero yaw (walking.plan).
    """
    if plan is None or plan.in_double_support or plan.next_footstep is None:
        return DOUBLE_SUPPORT
    swing = SIDE_INDEX.get(plan.swing_side)
    if swing is None:
        return DOUBLE_SUPPORT
    target = np.asarray(plan.next_footstep.position_xy, dtype=float)
    t0, t1 = float(plan.liftoff_time_s), float(plan.touchdown_time_s)
    if target.shape != (2,) or not (
        math.isfinite(target[0]) and math.isfinite(target[1]) and math.isfinite(t0)
        and math.isfinite(t1) and t1 > t0
    ):
        return DOUBLE_SUPPORT
    stance = (swing != LEFT, swing != RIGHT)
    return SupportPhase(
        stance=stance, swing_foot=swing, touchdown_xy=target, touchdown_yaw=0.0,
        liftoff_time_s=t0, touchdown_time_s=t1,
    )
