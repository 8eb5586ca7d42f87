"""Stage 1: the gait clock, the walking plans, the LIPM MPC and its QP, the planner system.

Public here: :func:`minimal_capture_shift`, the exact smallest hand shift of the
capture mode (:mod:`~drake_handmpc.walking.capture_shift`).

May import: core.
"""

from drake_handmpc.walking.capture_shift import minimal_capture_shift

__all__ = ["minimal_capture_shift"]
