"""The gait schedule: the one gait clock of the package.

Fixed timing in whole MPC steps (ticks of ``mpc.period_s``): cycle q starts at
tick ``offset + q C`` (C = double + single support ticks) with footstep q
touching down; double support lasts the first ``double_support_ticks`` ticks of
the cycle, then footstep q - 1 lifts off and footstep q is the single-support
stance foot until footstep q + 1 lands at the start of cycle q + 1. Footstep 0
is the initial ``gait.first_stance_side`` foot, footstep -1 the other one; sides
alternate. ``offset`` is the standing before the periodic clock starts: the walk
begins with ``gait.initial_double_support_s`` of double support, whose last
``double_support_s`` is cycle 0's.

A *stride* is two steps (two cycles). Its phase in [0, 1) is counted from the first
lift-off of a named foot (push experiments name the wall-side foot, so that one phase
means one foot state on every plant whichever foot it lifts first): phase 0 is that
foot's lift-off, ``single_support_s / stride`` (0.4545 with the defaults) its touchdown,
0.5 the other foot's lift-off. Push experiments place a push at a stride phase with
:func:`stride_phase_time_s`.

Times in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.core.config import GaitConfig, MpcConfig, gait_ticks
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_finite_scalar

_BELOW_ONE = float(np.nextafter(1.0, 0.0))  # the largest gait phase


def other_side(side: str) -> str:
    """The opposite foot side."""
    return "right" if side == "left" else "left"


def stride_duration_s(gait: GaitConfig | None = None) -> float:
    """One stride (two steps), seconds: ``2 (single_support_s + double_support_s)``."""
    gait = (gait or GaitConfig()).validate()
    return 2.0 * (gait.single_support_s + gait.double_support_s)


def first_liftoff_s(side: str, gait: GaitConfig | None = None) -> float:
    """The time (s) at which the ``side`` foot ("left" or "right") first lifts off:
    ``initial_double_support_s``, one step (single + double support) later when the
    ``side`` foot is the first stance foot."""
    if side not in ("left", "right"):
        raise ConfigError(f"side={side!r} must be 'left' or 'right'")
    gait = (gait or GaitConfig()).validate()
    later = side == gait.first_stance_side
    return gait.initial_double_support_s + (
        gait.single_support_s + gait.double_support_s if later else 0.0)


def stride_phase_time_s(gait_phase: float, side: str, gait: GaitConfig | None = None) -> float:
    """The time (s) at which a fraction ``gait_phase`` in [0, 1) of a stride has elapsed,
    counted from the first lift-off of the ``side`` foot (:func:`first_liftoff_s`)."""
    phase = require_finite_scalar("gait_phase", gait_phase)
    if not 0.0 <= phase < 1.0:
        raise ConfigError(f"gait_phase={gait_phase!r} must be in [0, 1)")
    gait = (gait or GaitConfig()).validate()
    return first_liftoff_s(side, gait) + phase * stride_duration_s(gait)


def touchdowns_after_s(time_s: float, count: int, side: str,
                       gait: GaitConfig | None = None) -> list[float]:
    """The first ``count`` touchdown times (s) of the ``side`` foot strictly after
    ``time_s`` (s): its first lift-off plus ``single_support_s``, then once a stride."""
    gait = (gait or GaitConfig()).validate()
    stride = stride_duration_s(gait)
    first = first_liftoff_s(side, gait) + gait.single_support_s
    start = max(0, math.floor((float(time_s) - first) / stride + 1e-9) + 1)
    return [first + (start + n) * stride for n in range(int(count))]


@dataclass(frozen=True)
class GaitSchedule:
    """Which foot stands, which swings, and when, at any time (the module's clock).

    A frozen value, built from a configuration by :meth:`from_config`.

    Attributes:
        first_stance_side: footstep 0's side (``gait.first_stance_side``).
        period_s: the clock's tick, the MPC step T, seconds.
        single_support_ticks, double_support_ticks: MPC steps of each support.
        offset_ticks: ticks of standing before cycle 0 starts (cycle 0's double
            support is the last ``double_support_ticks`` of the initial one).
        cycle_ticks: MPC steps per gait cycle (double + single support).
    """

    first_stance_side: str
    period_s: float
    single_support_ticks: int
    double_support_ticks: int
    offset_ticks: int
    cycle_ticks: int = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "cycle_ticks",
                           self.single_support_ticks + self.double_support_ticks)

    @classmethod
    def from_config(cls, gait: GaitConfig, mpc: MpcConfig) -> GaitSchedule:
        """The clock of ``gait`` (validated; durations whole multiples of the period) on
        the tick ``mpc.period_s`` (s) of any planner configuration.

        Raises:
            ConfigError: on invalid configuration (see ``config.gait_ticks``).
        """
        single, double, initial = gait_ticks(gait, mpc)
        return cls(gait.first_stance_side, mpc.period_s, single, double, initial - double)

    # ----------------------------------------------------------------- clock
    def side_of_footstep(self, index: int) -> str:
        """Side of footstep ``index`` (0: the first stance foot, -1: the other)."""
        first = self.first_stance_side
        return first if index % 2 == 0 else other_side(first)

    def tick_of(self, time_s: float) -> int:
        """The MPC step index of ``time_s`` (s); ConfigError unless on the grid."""
        t = require_finite_scalar("time_s", time_s)
        if t < -1e-9:
            raise ConfigError(f"time_s={time_s!r} must be >= 0")
        tick = int(round(t / self.period_s))
        if abs(t - tick * self.period_s) > 1e-6:
            raise ConfigError(
                f"time_s={time_s!r} is not a multiple of mpc.period_s={self.period_s!r}")
        return tick

    def cycle_of_tick(self, tick: int) -> int:
        """The gait cycle q of MPC step ``tick`` (0 during the initial double support)."""
        return max(0, (tick - self.offset_ticks) // self.cycle_ticks)

    def phase_index_of_tick(self, tick: int) -> int:
        """Index of the QP structure of ``tick``: ``(tick - offset) mod C`` in the
        periodic gait, ``C + tick`` during the initial standing."""
        gait_tick = tick - self.offset_ticks
        return self.cycle_ticks + tick if gait_tick < 0 else gait_tick % self.cycle_ticks

    def footstep_times(self, index: int) -> tuple[float, float]:
        """(liftoff, touchdown) of footstep ``index`` >= 1, in seconds."""
        C, nd = self.cycle_ticks, self.double_support_ticks
        T, offset = self.period_s, self.offset_ticks
        return ((index - 1) * C + nd + offset) * T, (index * C + offset) * T

    def state(self, time_s: float) -> dict:
        """Gait bookkeeping at any time (s): ``cycle``, ``stance_side``, ``swing_side``,
        ``in_double_support``, ``gait_phase`` (fraction of the cycle in [0, 1)),
        ``liftoff_time_s`` and ``touchdown_time_s`` of the current swing (s).

        During the initial double support the cycle is 0, ``in_double_support``
        is True and the phase is 0.
        """
        t = require_finite_scalar("time_s", time_s)
        C, nd, T = self.cycle_ticks, self.double_support_ticks, self.period_s
        cycle_time = C * T
        gait_time = t - self.offset_ticks * T
        # A tiny epsilon so t = q C T exactly lands in cycle q despite rounding.
        q = max(0, int(np.floor(gait_time / cycle_time + 1e-9)))
        elapsed = gait_time - q * cycle_time
        stance = self.side_of_footstep(q)
        liftoff, touchdown = self.footstep_times(q + 1)
        return {
            "cycle": q,
            "stance_side": stance,
            "swing_side": other_side(stance),
            "in_double_support": bool(elapsed < nd * T - 1e-9),
            "gait_phase": float(min(max(elapsed / cycle_time, 0.0), _BELOW_ONE)),
            "liftoff_time_s": liftoff,
            "touchdown_time_s": touchdown,
        }

    def clock(self, time_s: float) -> tuple[int, bool, float]:
        """``(cycle, in_double_support, gait_phase)`` of :meth:`state`, for a finite
        ``time_s`` (s) the caller has checked: the 1 kHz footstep port's per-tick
        part, in scalar arithmetic (no dict, no validation)."""
        cycle_time = self.cycle_ticks * self.period_s
        gait_time = time_s - self.offset_ticks * self.period_s
        q = max(0, math.floor(gait_time / cycle_time + 1e-9))
        elapsed = gait_time - q * cycle_time
        phase = min(max(elapsed / cycle_time, 0.0), _BELOW_ONE)
        return q, elapsed < self.double_support_ticks * self.period_s - 1e-9, phase
