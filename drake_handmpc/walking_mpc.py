"""The Stage-1 walking MPC's names, kept importable from their old home.

The code lives in :mod:`drake_handmpc.walking`: the plan types in
``walking.plan``, the gait clock in ``walking.gait``, the LIPM MPC (problem and
QP) in ``walking.lipm_mpc`` and ``walking.lipm_qp``, and its solver back ends in
``walking.backends``.
"""

from drake_handmpc.walking.gait import other_side
from drake_handmpc.walking.lipm_mpc import WalkingMpc
from drake_handmpc.walking.lipm_qp import _VIRTUAL_FOOTSTEP_WEIGHT
from drake_handmpc.walking.plan import (
    ComSegments,
    Footholds,
    Footstep,
    FootstepPlan,
    NoStepHalfPlane,
    WalkingPlan,
    validated_half_plane,
)

__all__ = [
    "ComSegments", "Footholds", "Footstep", "FootstepPlan", "NoStepHalfPlane", "WalkingMpc",
    "WalkingPlan", "_VIRTUAL_FOOTSTEP_WEIGHT", "other_side", "validated_half_plane",
]
