"""The hand contact phase's settings: how the hand makes, holds and breaks its contact.

A group of the whole-body controller's configuration (``whole_body.contact_phase`` in a
scenario), read by :class:`~drake_handmpc.hand.contact_phase.HandContactPhase`.
"""

# No `from __future__ import annotations`: yaml_load_typed reads the field types at run
# time and does not resolve string annotations.
import dataclasses

from drake_handmpc.core.checks import nonnegative, positive, validate_fields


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
    # The least normal force commanded while holding the contact (a preload), N.
    hold_force_n: float = nonnegative(3.0)
    # The commanded force ramps from the touch force to the plan over this time, s.
    force_ramp_s: float = nonnegative(0.04)
    # After the planner releases, the force ramps to zero over this time with the palm
    # held, before the palm leaves, s.
    unload_s: float = nonnegative(0.1)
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
