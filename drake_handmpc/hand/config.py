"""The hand's settings, the scenario's ``hand`` block (:class:`HandConfig`).

One block for the hand: which hand makes the contact, how far past the surface its
target lies, how the hand planner system runs (its tick, the hand's rest point, its
release), the contact phase (:class:`ContactPhaseConfig`, read by
:class:`~drake_handmpc.hand.contact_phase.HandContactPhase`) and the ``reach`` task's
scripted reach (:class:`ReachConfig`). The planning itself (the hand's speed, the arm's
length, the MIQP's options) is the contact planner's ``ContactPlannerConfig``.
"""

# No `from __future__ import annotations`: yaml_load_typed reads the field types at run
# time and does not resolve string annotations.
import dataclasses

from drake_handmpc.core.checks import nonnegative, positive, validate_fields
from drake_handmpc.core.config import SIDES
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_array,
    require_nonnegative,
    require_positive,
)


@dataclasses.dataclass
class ContactPhaseConfig:
    """How the hand makes, holds and breaks its contact (``HandContactPhase``)."""

    # The approach is guarded within this gap of the palm's sphere to the surface, m
    # (0: unguarded, the position task alone).
    guard_distance_m: float = nonnegative(0.03)
    # Normal hand speed allowed at the surface, m/s.
    impact_velocity_mps: float = positive(0.05)
    # The guard's speed profile sqrt(v_impact^2 + 2 a gap): its deceleration a, m/s^2.
    guard_deceleration_mps2: float = positive(1.0)
    # Gain of the guard's normal speed servo, 1/s.
    guard_velocity_gain: float = positive(80.0)
    # Filtered measured normal force that, with the palm at the surface, is the touch, N.
    touch_force_n: float = positive(2.0)
    # The palm sphere's gap to the surface below which a force counts as the touch, m.
    touch_gap_m: float = nonnegative(0.02)
    # While holding, the palm target lies this far past the surface, m (the position
    # task's ``contact_kp`` then pulls a separating hand back).
    hold_press_depth_m: float = nonnegative(0.0)
    # The least normal force commanded while holding the contact (a preload), N. At 3 N
    # the humanoid's palm crept along the wall as a plan tapered off (the arm's own few
    # newtons along the surface exceed mu times a 2-3 N normal force): 10 N holds it.
    hold_force_n: float = nonnegative(10.0)
    # The commanded force ramps from the touch force to the plan over this time, s.
    force_ramp_s: float = nonnegative(0.04)
    # After the planner releases, the force ramps to zero over this time with the palm
    # held, before the palm leaves, s.
    unload_s: float = nonnegative(0.1)
    # After unloading, the palm target moves to the rest point along a minimum-jerk path
    # over this time, s (0: it jumps there). A jump swung the humanoid's arm hard enough
    # to knock its CoM 0.055 m/s toward the wall just after the plan let the hand go.
    retract_s: float = nonnegative(0.5)
    # The retraction starts this far off the surface from the palm, along the candidate's
    # normal, m, so the palm leaves the surface at once instead of hovering on it.
    retract_lift_m: float = nonnegative(0.01)
    # First-order low-pass time constant of the measured hand force the touch detection
    # sees, s (0: unfiltered). The force feedback takes the sensor as it is: measured on
    # the demo, feeding it the 5 ms filtered force gave 6 touches instead of 4.
    filter_time_constant_s: float = nonnegative(0.005)
    # The touch threshold is at least this multiple of the noise standard deviation the
    # touch filter leaves of the wrist sensor's noise (dimensionless; 0: touch_force_n
    # alone): a noisy sensor otherwise reads a touch in free air.
    touch_noise_multiple: float = nonnegative(3.0)
    # The force feedback's own low-pass time constant per newton of the wrist sensor's
    # noise standard deviation, s/N (0: unfiltered feedback): 0.001 gives 10 ms at 10 N
    # noise and none on a noiseless sensor. The commanded force passes the same filter
    # before the two are compared, so the filter's delay does not enter the error.
    feedback_filter_s_per_n: float = nonnegative(0.001)


    def validate(self, prefix: str = "contact_phase") -> "ContactPhaseConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        validate_fields(self, prefix)
        return self


@dataclasses.dataclass
class ReachConfig:
    """The ``reach`` task: move the controller's hand to one candidate and hold a force."""

    # Name of the wall candidate to reach (empty: the first one).
    candidate: str = ""
    # Time the reach starts, in seconds.
    start_s: float = 0.5
    # Duration of the hand's approach to the point, in seconds.
    approach_s: float = 1.0
    # Commanded normal force once in contact, in newtons (force ON the robot along n; the
    # hand contact phase ramps it from the touch force over hand.contact_phase's
    # force_ramp_s).
    force_n: float = 30.0
    # Time in contact before the hand releases (0: never), in seconds.
    hold_s: float = 2.0

    def validate(self, prefix: str = "hand.reach") -> "ReachConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        require_nonnegative(f"{prefix}.start_s", self.start_s)
        require_positive(f"{prefix}.approach_s", self.approach_s)
        require_nonnegative(f"{prefix}.force_n", self.force_n)
        require_nonnegative(f"{prefix}.hold_s", self.hold_s)
        return self


@dataclasses.dataclass
class HandConfig:
    """The hand: its side, its press depth, the hand planner system's tick, rest point and
    release, the contact phase and the ``reach`` task."""

    # Which hand makes the contact: "left" or "right" (the controller's hand task and
    # free arm, the station's palm and shoulder, the contact phase's palm all follow it).
    side: str = "right"
    # How far past the surface (along -normal) the palm's position target lies while
    # reaching, in meters, so the hand presses on the surface rather than hovering at it
    # (the contact planner's reach and the reach task alike).
    press_depth_m: float = 0.01
    # The hand planner system's tick, in seconds.
    period_s: float = 0.01
    # The hand's rest point relative to the shoulder, world (x, y, z), in meters.
    rest_offset_m: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, -0.55])
    # How long RELEASING lasts before IDLE, in seconds.
    release_time_s: float = 0.3
    # How long the plan's slack must stay below contact_planner.release_threshold, in
    # contact, before the hand lets go, in seconds (0, the default: at once): a need that
    # comes back within it keeps the same contact instead of a release and a recall. The
    # README's "The hand contact" gives its measured effect on the demo and the robustness
    # cases, and why it is off by default.
    release_hold_s: float = 0.0
    # The contact's approach, touch, force ramp, release and wrist-sensor filter.
    contact_phase: ContactPhaseConfig = dataclasses.field(default_factory=ContactPhaseConfig)
    # The reach task's scripted reach (task: reach).
    reach: ReachConfig = dataclasses.field(default_factory=ReachConfig)

    def validate(self, prefix: str = "hand") -> "HandConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        if self.side not in SIDES:
            raise ConfigError(f"{prefix}.side={self.side!r} must be one of {SIDES}")
        require_nonnegative(f"{prefix}.press_depth_m", self.press_depth_m)
        require_positive(f"{prefix}.period_s", self.period_s)
        require_finite_array(f"{prefix}.rest_offset_m", self.rest_offset_m, (3,))
        require_nonnegative(f"{prefix}.release_time_s", self.release_time_s)
        require_nonnegative(f"{prefix}.release_hold_s", self.release_hold_s)
        self.contact_phase.validate(f"{prefix}.contact_phase")
        self.reach.validate(f"{prefix}.reach")
        return self
