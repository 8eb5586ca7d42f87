"""Typed configuration schemas, one dataclass per concern.

Every schema loads with ``pydrake.common.yaml.yaml_load_typed`` (plain float,
int, str and list fields, all with defaults) and has a ``validate()`` that
raises :class:`~drake_handmpc.core.errors.ConfigError` naming the field and its
value, e.g. ``"mpc.period_s=0.0 must be finite and > 0"``. The loader accepts
NaN and negative numbers, so call ``validate()`` after every load.

Defaults are the paper's (Mason et al., ICRA 2018, Sec. V-C): mass 62.5 kg, CoM
height 0.78 m, MPC step 0.1 s over 1.6 s, single support 1.0 s, double support
0.1 s, conservative support polygon scaled by 0.1.

New schemas are appended at the END of this file. No ``from __future__ import
annotations`` here: ``yaml_load_typed`` needs the field types as real types.
"""

import math
import typing
from dataclasses import dataclass, field

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_scalar,
    require_nonnegative,
    require_positive,
    require_positive_int,
)

SIDES = ("left", "right")
"""The two foot sides; the left foot is on the +y side of the right one."""

MPC_SOLVERS = ("daqp", "osqp")
TERMINAL_MODES = ("none", "capture")
"""Values of ``MpcConfig.terminal``: the paper's Stage 1, or with the capture condition."""
"""Stage-1 QP back ends: daqp (dual active set, the fast one) or Drake's OSQP."""


MAX_HORIZON_STEPS = 200
"""The longest MPC horizon accepted, in steps (20 s at the paper's 0.1 s step; the
paper's is 16). The condensed QP's matrices grow with its square: a horizon of 10^6
steps would ask for about 22 TiB, so a longer one is refused before anything is built."""
MAX_PUSH_FORCE_N = 1.0e4
"""The largest push accepted, in newtons: 16 times the default robot's weight (62.5 kg x
9.81 m/s^2 = 613 N), far past any push a robot recovers from, and finite for the
integrator (a 1e308 N push overflows it)."""


def max_walking_speed_mps(gait: "GaitConfig") -> tuple[float, float]:
    """The fastest steady walk the footstep limits allow, (vx, vy) in m/s.

    Each step cycle (single plus double support) moves a foot at most
    ``max_step_length_m`` ahead of the other, so the CoM advances at most that much per
    cycle; sideways, two steps widen the stance to ``max_step_width_m`` and narrow it to
    ``min_step_width_m``, a net ``max - min`` per two cycles. With the defaults:
    0.3 m / 1.1 s = 0.273 m/s forward and 0.25 m / 2.2 s = 0.114 m/s sideways.
    """
    cycle = gait.single_support_s + gait.double_support_s
    return (gait.max_step_length_m / cycle,
            (gait.max_step_width_m - gait.min_step_width_m) / (2.0 * cycle))


def check_walking_velocity(name: str, velocity, gait: "GaitConfig") -> list:
    """``velocity`` (vx, vy) in m/s as floats, or ConfigError naming ``name`` when a
    component is not finite or exceeds :func:`max_walking_speed_mps` (a command no
    footstep sequence can follow; 1e300 m/s made every MPC solve fail)."""
    values = [require_finite_scalar(name, value) for value in velocity]
    limits = max_walking_speed_mps(gait)
    for value, limit, axis in zip(values, limits, "xy", strict=False):
        if abs(value) > limit + 1e-12:
            raise ConfigError(
                f"{name}={list(velocity)!r}: |v{axis}| = {abs(value):g} m/s is more than the "
                f"{limit:.3g} m/s the gait's footstep limits allow (max_walking_speed_mps)")
    return values


def _prefixed(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _require_choice(name: str, value, choices) -> None:
    if value not in choices:
        raise ConfigError(f"{name}={value!r} must be one of {choices}")


@dataclass
class RobotConfig:
    """The robot as the LIPM sees it: a point mass at constant height on two box feet."""

    mass_kg: float = 62.5
    """Total mass in kilograms (paper: 62.5 kg)."""
    com_height_m: float = 0.78
    """Constant CoM height above the ground in metres (paper: 0.78 m)."""
    foot_length_m: float = 0.22
    """Foot sole length along world x, in metres (feet keep zero yaw)."""
    foot_width_m: float = 0.12
    """Foot sole width along world y, in metres."""

    def validate(self, prefix: str = "robot") -> "RobotConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        for name in ("mass_kg", "com_height_m", "foot_length_m", "foot_width_m"):
            require_positive(_prefixed(prefix, name), getattr(self, name))
        return self


@dataclass
class GaitConfig:
    """Fixed gait timing and the footstep kinematic limits.

    A gait cycle is one double-support phase followed by one single-support
    phase; the cycle starts at t = 0 in double support with both feet at
    ``(0, +-nominal_step_width_m / 2)``. Step limits are relative to the
    previous foot (the stance foot for the next step).
    """

    single_support_s: float = 1.0
    """Single-support duration in seconds (paper: 1.0 s)."""
    double_support_s: float = 0.1
    """Double-support duration in seconds (paper: 0.1 s)."""
    initial_double_support_s: float = 1.0
    """Double support the gait starts with, in seconds (>= double_support_s).

    With the paper's tiny conservative polygon the ZMP is pinned to the foot
    centres in single support, so the CoM must already swing toward the first
    stance foot when it lifts the other: the walk starts from standing with this
    longer double support, the ZMP free in the box spanning both feet."""
    max_step_length_m: float = 0.3
    """Largest |x| offset of a footstep from the previous foot, in metres."""
    min_step_width_m: float = 0.15
    """Smallest lateral distance between consecutive feet, in metres."""
    max_step_width_m: float = 0.4
    """Largest lateral distance between consecutive feet, in metres."""
    nominal_step_width_m: float = 0.2
    """Lateral foot distance at rest and the initial stance, in metres."""
    first_stance_side: str = "left"
    """The foot that stays on the ground during the first single support."""

    def validate(self, prefix: str = "gait") -> "GaitConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        require_positive(_prefixed(prefix, "single_support_s"), self.single_support_s)
        require_nonnegative(_prefixed(prefix, "double_support_s"), self.double_support_s)
        require_nonnegative(
            _prefixed(prefix, "initial_double_support_s"), self.initial_double_support_s
        )
        if self.initial_double_support_s < self.double_support_s:
            raise ConfigError(
                f"{_prefixed(prefix, 'initial_double_support_s')}="
                f"{self.initial_double_support_s!r} must be >= "
                f"{_prefixed(prefix, 'double_support_s')}={self.double_support_s!r}"
            )
        require_positive(_prefixed(prefix, "max_step_length_m"), self.max_step_length_m)
        require_nonnegative(_prefixed(prefix, "min_step_width_m"), self.min_step_width_m)
        require_positive(_prefixed(prefix, "max_step_width_m"), self.max_step_width_m)
        require_positive(_prefixed(prefix, "nominal_step_width_m"), self.nominal_step_width_m)
        if self.max_step_width_m < self.min_step_width_m:
            raise ConfigError(
                f"{_prefixed(prefix, 'max_step_width_m')}={self.max_step_width_m!r} must be >= "
                f"{_prefixed(prefix, 'min_step_width_m')}={self.min_step_width_m!r}"
            )
        if not self.min_step_width_m <= self.nominal_step_width_m <= self.max_step_width_m:
            raise ConfigError(
                f"{_prefixed(prefix, 'nominal_step_width_m')}={self.nominal_step_width_m!r} "
                f"must lie in [min_step_width_m, max_step_width_m] = "
                f"[{self.min_step_width_m!r}, {self.max_step_width_m!r}]"
            )
        _require_choice(_prefixed(prefix, "first_stance_side"), self.first_stance_side, SIDES)
        return self


@dataclass
class MpcConfig:
    """Stage-1 walking MPC (Herdt et al. 2010 with the slack S of paper Sec. IV-A).

    The cost is ``0.5 * (jerk_weight |U|^2 + velocity_weight |V - v_ref|^2 +
    zmp_weight |Z - foot centre|^2 + slack_weight |S|^2 +
    footstep_regularization_weight |F_j - F_{j-1} - stride|^2 +
    lateral_path_weight |F_j,y - path_j|^2)`` summed over the horizon and both axes
    (the path term: the lateral axis only; U in m/s^3, V in m/s, Z, S and footsteps F
    in m).
    """

    period_s: float = 0.1
    """MPC step T in seconds (paper: 0.1 s)."""
    horizon_steps: int = 16
    """Horizon length N in steps (paper: 16, i.e. 1.6 s)."""
    jerk_weight: float = 1e-4
    """Weight on CoM jerk squared, per (m/s^3)^2."""
    velocity_weight: float = 1.0
    """Weight on CoM velocity tracking error squared, per (m/s)^2."""
    zmp_weight: float = 10.0
    """Weight on the ZMP distance to the support foot centre squared, per m^2."""
    slack_weight: float = 1e6
    """Weight on the ZMP slack S squared, per m^2; large so stepping is preferred.

    A quadratic penalty leaves S = multiplier / weight (micrometres) wherever a
    ZMP bound is active; 1e8 made daqp fail on this QP's conditioning."""
    footstep_regularization_weight: float = 100.0
    """Pulls each footstep to the nominal stride from the previous foot, per m^2.

    Nominal stride: ``v_ref_x * cycle duration`` along x, +-nominal_step_width_m
    along y. Without it the footsteps under-stride: 0.16 m/s instead of 0.2."""
    lateral_path_weight: float = 0.0
    """Pulls each planned footstep's lateral position to the walking path, per m^2.

    The path is the line along x through the mid point of the initial stance, moved
    laterally by the commanded lateral velocity times the footstep's touchdown time; a
    footstep's target on it is +-nominal_step_width_m / 2. 0 (the paper's cost, which
    tracks a velocity only): after a push the feet keep whatever lateral offset the
    recovery gave them."""
    support_polygon_scale: float = 0.1
    """Conservative polygon = foot box scaled by this factor about its centre (paper: 0.1)."""
    out_of_reach_polygon_scale: float = 0.0
    """The scale Stage 1 plans with instead while the hand planner reports that no
    candidate has been within the arm's reach for ``contact_planner.out_of_reach_after_s``
    and the hand is free (its ``hand_out_of_reach`` output); in [0, 1], 0:
    ``support_polygon_scale`` always, as the paper.

    Not in the paper. The conservative polygon is there to call the hand early; while no
    wall is in reach there is no hand to call, and with e.g. 0.9 the robot then steps on
    its real foot, like the strongest stepping-only baseline, until a candidate comes
    within reach."""
    max_slack_m: float = 0.5
    """Bound on |S| per axis in metres, keeping the QP bounded."""
    solver: str = "daqp"
    """QP back end, one of MPC_SOLVERS."""
    osqp_eps: float = 1e-5
    """OSQP absolute and relative tolerance (1e-3, OSQP's default, leaves cm of ZMP error)."""
    max_solver_iterations: int = 2000
    """Iteration cap per solve; a solve hitting it counts as failed."""
    body_keep_out_margin_m: float = 0.05
    """Capture mode: the planned CoM keeps this far inside the plant's body keep-out
    half-planes (m; the rows ``n . c_k >= d + margin`` at every sample), so tracking
    error between samples does not touch the wall. Only used with body half-planes."""
    kind: typing.ClassVar[str] = "lipm_mpc"
    """The Stage-1 kind a scenario names this planner by (``mpc: {kind: lipm_mpc}``)."""

    terminal: str = "capture"
    """What the plan must satisfy at the horizon end, one of TERMINAL_MODES.

    ``none``: nothing; the paper's Stage 1 exactly (ZMP rows with slack S_k,
    S_k = 0 for the first N_D steps, quadratic slack cost). Without it the
    horizon end hides a fall and the slack rises too late for a hand to help.
    ``capture`` (not in the paper): one virtual footstep after the horizon,
    bound like a planned one (kinematic limits relative to the last planned
    footstep, no-step half-planes), must hold the capture point
    ``c_N + v_N / omega`` at the horizon end in its conservative box shifted by
    the last slack S_N (see ``drake_handmpc.walking.lipm_mpc``)."""

    def summary_keys(self) -> dict:
        """Its keys in a run's summary: the terminal mode, the slack bound (m) and the QP
        back end."""
        return {"stage1_terminal": self.terminal, "slack_bound_m": float(self.max_slack_m),
                "solver": self.solver}

    def validate(self, prefix: str = "mpc") -> "MpcConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        require_positive(_prefixed(prefix, "period_s"), self.period_s)
        require_positive_int(_prefixed(prefix, "horizon_steps"), self.horizon_steps)
        if self.horizon_steps > MAX_HORIZON_STEPS:
            raise ConfigError(
                f"{_prefixed(prefix, 'horizon_steps')}={self.horizon_steps!r} must be <= "
                f"{MAX_HORIZON_STEPS} (MAX_HORIZON_STEPS; the QP grows with its square)")
        for name in ("jerk_weight", "velocity_weight", "slack_weight"):
            require_positive(_prefixed(prefix, name), getattr(self, name))
        require_nonnegative(_prefixed(prefix, "zmp_weight"), self.zmp_weight)
        require_positive(
            _prefixed(prefix, "footstep_regularization_weight"),
            self.footstep_regularization_weight,
        )
        require_nonnegative(_prefixed(prefix, "lateral_path_weight"), self.lateral_path_weight)
        scale = require_positive(_prefixed(prefix, "support_polygon_scale"),
                                 self.support_polygon_scale)
        if scale > 1.0:
            raise ConfigError(
                f"{_prefixed(prefix, 'support_polygon_scale')}={self.support_polygon_scale!r} "
                "must be in (0, 1]: the conservative polygon lies inside the foot"
            )
        out_of_reach = require_nonnegative(_prefixed(prefix, "out_of_reach_polygon_scale"),
                                           self.out_of_reach_polygon_scale)
        if out_of_reach > 1.0:
            raise ConfigError(
                f"{_prefixed(prefix, 'out_of_reach_polygon_scale')}="
                f"{self.out_of_reach_polygon_scale!r} must be in [0, 1] (0: off; 1: the "
                "real foot)")
        require_positive(_prefixed(prefix, "max_slack_m"), self.max_slack_m)
        require_nonnegative(_prefixed(prefix, "body_keep_out_margin_m"),
                            self.body_keep_out_margin_m)
        _require_choice(_prefixed(prefix, "solver"), self.solver, MPC_SOLVERS)
        require_positive(_prefixed(prefix, "osqp_eps"), self.osqp_eps)
        require_positive_int(_prefixed(prefix, "max_solver_iterations"),
                             self.max_solver_iterations)
        _require_choice(_prefixed(prefix, "terminal"), self.terminal, TERMINAL_MODES)
        return self


def gait_ticks(gait: GaitConfig, mpc: MpcConfig) -> tuple[int, int, int]:
    """The gait durations as whole MPC steps.

    Returns:
        (single_support_ticks, double_support_ticks, initial_double_support_ticks).

    Raises ConfigError unless all durations are multiples of ``mpc.period_s``
    (to 1e-9 relative), the single support lasts at least one step, and the
    whole cycle fits in the horizon at least once (so a footstep is planned).
    """
    gait.validate()
    mpc.validate()
    ticks = []
    for name in ("single_support_s", "double_support_s", "initial_double_support_s"):
        value = getattr(gait, name)
        ratio = value / mpc.period_s
        count = round(ratio)
        if not math.isclose(ratio, count, rel_tol=0.0, abs_tol=1e-9 * max(1.0, ratio)):
            raise ConfigError(
                f"gait.{name}={value!r} must be a whole multiple of mpc.period_s={mpc.period_s!r}"
            )
        ticks.append(count)
    single, double, initial = ticks
    if single < 1:
        raise ConfigError(
            f"gait.single_support_s={gait.single_support_s!r} must be >= one MPC step"
        )
    if single + double > mpc.horizon_steps:
        raise ConfigError(
            f"gait cycle {gait.single_support_s + gait.double_support_s!r} s is longer than the "
            f"horizon mpc.horizon_steps={mpc.horizon_steps!r} x {mpc.period_s!r} s: no footstep "
            "would ever be planned"
        )
    return single, double, initial


@dataclass
class PushConfig:
    """A constant external force on the CoM over a time window (zero force: no push)."""

    force_n: float = 0.0
    """Force magnitude in newtons."""
    start_s: float = 1.0
    """Push onset in seconds of simulated time."""
    duration_s: float = 0.1
    """Push duration in seconds."""
    direction: list[float] = field(default_factory=lambda: [1.0, 0.0])
    """Direction in world, (x, y) or (x, y, z); normalized on use."""

    def validate(self, prefix: str = "push") -> "PushConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        require_nonnegative(_prefixed(prefix, "force_n"), self.force_n)
        if self.force_n > MAX_PUSH_FORCE_N:
            raise ConfigError(f"{_prefixed(prefix, 'force_n')}={self.force_n!r} must be <= "
                              f"{MAX_PUSH_FORCE_N:g} N (MAX_PUSH_FORCE_N)")
        require_nonnegative(_prefixed(prefix, "start_s"), self.start_s)
        require_nonnegative(_prefixed(prefix, "duration_s"), self.duration_s)
        name = _prefixed(prefix, "direction")
        if len(self.direction) not in (2, 3):
            raise ConfigError(f"{name}={self.direction!r} must have 2 or 3 components")
        components = [require_finite_scalar(name, value) for value in self.direction]
        if math.hypot(*components) < 1e-9:
            raise ConfigError(f"{name}={self.direction!r} must be a non-zero vector")
        return self

    def force_vector(self) -> tuple[float, float, float]:
        """The push force (3,) in world, in newtons."""
        self.validate()
        components = [float(value) for value in self.direction] + [0.0] * (3 - len(self.direction))
        norm = math.hypot(*components)
        return tuple(self.force_n * value / norm for value in components)
