"""The whole-body controller's status: what a tick produced (:class:`TickOutcome`), the
``controller_status`` output (:class:`ControllerStatus`) and the layout of the counters it is
read from, the first group of the controller's ``memory`` discrete state."""

from __future__ import annotations

import dataclasses
import enum

import numpy as np


class TickOutcome(enum.IntEnum):
    """What produced the stored actuation (``ControllerStatus.outcome``)."""

    NOT_RUN = 0
    QP = 1
    HOLD_PREVIOUS = 2
    GRAVITY_COMPENSATION = 3


@dataclasses.dataclass(frozen=True)
class ControllerStatus:
    """The ``controller_status`` output.

    Attributes:
        outcome: a ``TickOutcome`` value of the last tick.
        qp_exitflag: daqp's exit flag of the last solve (1 = optimal; 0 before any).
        qp_iterations: daqp iterations of the last solve.
        solve_count: QP solves so far. failure_count: failed solves (or non-finite
            inputs) so far. consecutive_failures: failures since the last success.
        gravity_fallback_count: ticks that used gravity compensation.
        first_failure_time_s: the time of the first failed tick, s (None before any).
        inputs_s, kinematics_s, assembly_s, solve_s: wall time of the last tick's parts
            (input evaluation, which includes upstream systems; plant kinematics; tasks
            and QP matrices; daqp), seconds. total_s: the whole tick, seconds. Timings
            live in the scratch, not in state, so simulations stay deterministic.
    """

    outcome: int
    qp_exitflag: int
    qp_iterations: int
    solve_count: int
    failure_count: int
    consecutive_failures: int
    gravity_fallback_count: int
    first_failure_time_s: float | None
    inputs_s: float
    kinematics_s: float
    assembly_s: float
    solve_s: float
    total_s: float


# Indices into the ``counters`` discrete state group.
(C_OUTCOME, C_EXITFLAG, C_ITER, C_SOLVES, C_FAILS, C_CONSEC, C_GRAVITY,
 C_FIRST_FAILURE_S) = range(8)  # the last: the first failed tick's time, s (-1 before)
NUM_COUNTERS = 8
TIMING_COLUMNS = ("inputs", "kinematics", "assembly", "solve", "total")


def initial_counters() -> np.ndarray:
    """(NUM_COUNTERS,) the counters before the first tick (no failure yet: -1)."""
    counters = np.zeros(NUM_COUNTERS)
    counters[C_FIRST_FAILURE_S] = -1.0
    return counters


def status_from_counters(counters: np.ndarray, timing=None) -> ControllerStatus:
    timing = np.zeros(len(TIMING_COLUMNS)) if timing is None else timing
    return ControllerStatus(
        outcome=int(counters[C_OUTCOME]),
        qp_exitflag=int(counters[C_EXITFLAG]),
        qp_iterations=int(counters[C_ITER]),
        solve_count=int(counters[C_SOLVES]),
        failure_count=int(counters[C_FAILS]),
        consecutive_failures=int(counters[C_CONSEC]),
        gravity_fallback_count=int(counters[C_GRAVITY]),
        first_failure_time_s=(float(counters[C_FIRST_FAILURE_S])
                              if counters[C_FIRST_FAILURE_S] >= 0.0 else None),
        inputs_s=float(timing[0]),
        kinematics_s=float(timing[1]),
        assembly_s=float(timing[2]),
        solve_s=float(timing[3]),
        total_s=float(timing[4]),
    )
