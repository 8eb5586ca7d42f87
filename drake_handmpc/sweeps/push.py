"""The push-recovery case: the maximum recoverable impulse of one sweep cell.

Used by ``push-sweep`` (the paper's Fig. 4) and ``push-map`` (direction x
gait phase x wall distance): the case, its one push on either plant, and the bisection
over pushes. The protocol's geometry (wall distances, gait phase, the run window, the
stepping record) is :mod:`drake_handmpc.sweeps.push_protocol`.

One cell is a :class:`PushRecoveryCase`, a frozen dataclass of plain values (it
pickles and goes through :func:`~drake_handmpc.sweeps.cases.make_case`); the
sweep worker :func:`max_impulse_worker` builds its own Diagram from it, so it
runs the same serially, in a process pool or on a Ray node.

The measurement
    At a fixed push duration ``T`` (0.1 s by default) the largest survived push
    force ``F*`` is found by bisection (:func:`bisect_max_force`) on
    ``[force_min_n, force_max_n]`` down to ``force_tol_n``; the maximum
    recoverable impulse is ``F* T`` (both are in the output). ``survives(F)``
    runs the whole closed loop once with a push of ``F`` newtons
    (:func:`~drake_handmpc.running.closed_loop.run_closed_loop` on the case's
    scenario, :func:`case_scenario`) and reads the plant's one fall flag,
    ``summary["fell"]``:

    - ``plant="lipm"``: the reduced closed loop (Stage-1 MPC, LIPM plant, hand
      planner and reduced hand next to the wall) of the shipped ``lipm_push``;
      the fall is the LipmPlant's latched capture-point criterion.
    - ``plant="humanoid"``: the full humanoid Diagram on the shipped ``default``
      demo scenario; the fall is the definition of
      :mod:`drake_handmpc.stations.falls`.

    A second bracket over the same runs counts a push as recovered only within
    the contact's limits (no fall, the hand's true normal force within its
    candidate's limit, little slip: :mod:`drake_handmpc.running.push_limits`);
    the tables' gains use it. Each bracket keeps its smallest failing run,
    classified by what failed first.

Seeds
    Every case carries ``seed``. The reduced closed loop is deterministic and
    draws no random numbers, so for ``lipm`` the seed only labels the case; the
    humanoid closed loop receives it (sensor noise).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from drake_handmpc.core.config import GaitConfig, PushConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_array,
    require_finite_scalar,
    require_nonnegative,
    require_nonnegative_int,
    require_positive,
)
from drake_handmpc.environment import only_surface
from drake_handmpc.environment.surface import FOOT_CLEARANCE_M
from drake_handmpc.running import push_limits
from drake_handmpc.running.closed_loop import run_closed_loop
from drake_handmpc.sweeps.case_yaml import (
    CASE_SCENARIOS,
    check_overrides,
    check_stage1,
    merged_text,
)
from drake_handmpc.sweeps.push_protocol import (
    MONOTONIC_GRID_POINTS,
    PLANTS,
    REAL_POLYGON_SCALE,
    STAGE1_POLYGONS,
    TOWARD_WALL_XY,
    bisect_max_force,
    plant_wall_side,
    protocol_settle_s,
    push_start_for_phase,
    recovery_steps_allowed,
    stepping_record,
    touchdowns_from_log,
    wall_y_for_recovery_steps,
)

# --------------------------------------------------------------------------- the case


@dataclasses.dataclass(frozen=True)
class PushRecoveryCase:
    """One cell of a push-recovery sweep (plain values only: it pickles and hashes).

    Attributes:
        plant: ``"lipm"`` or ``"humanoid"``.
        recovery_steps: the wall-distance label, recovery steps allowed before hand contact.
        wall_y_m: the wall face y, m (from the label by :func:`wall_y_for_recovery_steps`).
        foot_clearance_m: footstep distance kept from the wall face, m.
        gait_phase: fraction of the stride at push onset, in [0, 1).
        push_start_s: push onset, s (from the phase by :func:`push_start_for_phase`).
        push_direction_xy: unit push direction in world (x, y); (0, 1) is toward the wall.
        push_duration_s: the fixed push duration T, s.
        hand_enabled: whether the hand planner may make a contact.
        seed: random seed of the run (see the module docstring).
        settle_s: simulated time after the push ends within which a fall counts, s.
        force_min_n: lower end of the bisection, N (checked to be survived).
        force_max_n: search ceiling, N (a survived ceiling is reported as censored).
        force_tol_n: bisection bracket width at which to stop, N.
        mu: friction coefficient of every wall candidate.
        stage1: YAML mapping with ``mpc`` and/or ``contact_planner`` fields set on
            both plants (e.g. ``{mpc: {terminal: none}, contact_planner: {trigger:
            dcm}}``); ``"{}"`` keeps the defaults.
        overrides: YAML mapping of ``whole_body`` and ``hand`` fields set on every run
            (e.g. ``{whole_body: {feedback_force_in_dynamics: measured}}``); ``"{}"``
            keeps the defaults. The reduced model, which has no whole-body controller
            and no contact phase, refuses ``whole_body`` and ``hand.contact_phase``.
        wall_side: the plant's wall-side foot, "left" or "right" (:func:`plant_wall_side`);
            the gait phase counts from its first lift-off.
        stage1_polygon: one of ``STAGE1_POLYGONS``: ``"real"`` replaces the
            ``mpc.support_polygon_scale`` by ``REAL_POLYGON_SCALE`` (the strongest
            stepping-only baseline).
        monotonic_grid_points: forces of the coarse grid below the bracket that are run
            to check that survival is monotonic in the force (0: no check).
    """

    plant: str = "lipm"
    recovery_steps: int = 1
    wall_y_m: float = 0.7
    foot_clearance_m: float = FOOT_CLEARANCE_M
    gait_phase: float = 0.5
    push_start_s: float = 2.1
    push_direction_xy: tuple[float, float] = TOWARD_WALL_XY
    push_duration_s: float = 0.1
    hand_enabled: bool = True
    seed: int = 0
    settle_s: float = 3.0
    force_min_n: float = 0.0
    force_max_n: float = 800.0
    force_tol_n: float = 5.0
    mu: float = 1.0
    stage1: str = "{}"
    overrides: str = "{}"
    wall_side: str = "left"
    stage1_polygon: str = "conservative"
    monotonic_grid_points: int = MONOTONIC_GRID_POINTS

    @property
    def duration_s(self) -> float:
        """Simulated time of one run: push onset + push + settle, s."""
        return self.push_start_s + self.push_duration_s + self.settle_s

    def validate(self) -> PushRecoveryCase:
        """Raises ConfigError naming the first invalid field; returns self."""
        if self.plant not in PLANTS:
            raise ConfigError(f"case.plant={self.plant!r} must be one of {PLANTS}")
        require_nonnegative_int("case.recovery_steps", self.recovery_steps)
        require_finite_scalar("case.wall_y_m", self.wall_y_m)
        require_nonnegative("case.foot_clearance_m", self.foot_clearance_m)
        phase = require_finite_scalar("case.gait_phase", self.gait_phase)
        if not 0.0 <= phase < 1.0:
            raise ConfigError(f"case.gait_phase={self.gait_phase!r} must be in [0, 1)")
        require_nonnegative("case.push_start_s", self.push_start_s)
        direction = require_finite_array("case.push_direction_xy", self.push_direction_xy, (2,))
        if abs(float(np.linalg.norm(direction)) - 1.0) > 1e-9:
            raise ConfigError(
                f"case.push_direction_xy={self.push_direction_xy!r} must be a unit vector"
            )
        require_positive("case.push_duration_s", self.push_duration_s)
        if not isinstance(self.hand_enabled, bool):
            raise ConfigError(f"case.hand_enabled={self.hand_enabled!r} must be a bool")
        require_nonnegative_int("case.seed", self.seed)
        require_positive("case.settle_s", self.settle_s)
        lo = require_nonnegative("case.force_min_n", self.force_min_n)
        hi = require_positive("case.force_max_n", self.force_max_n)
        if not hi > lo:
            raise ConfigError(
                f"case.force_max_n={self.force_max_n!r} must be > case.force_min_n={lo!r}"
            )
        require_positive("case.force_tol_n", self.force_tol_n)
        require_positive("case.mu", self.mu)
        check_stage1(self.stage1)
        check_overrides(self.overrides, self.plant)
        if self.wall_side not in ("left", "right"):
            raise ConfigError(f"case.wall_side={self.wall_side!r} must be 'left' or 'right'")
        if self.stage1_polygon not in STAGE1_POLYGONS:
            raise ConfigError(f"case.stage1_polygon={self.stage1_polygon!r} must be one of "
                              f"{STAGE1_POLYGONS}")
        require_nonnegative_int("case.monotonic_grid_points", self.monotonic_grid_points)
        return self

    def stage1_text(self) -> str:
        """The case's ``stage1`` YAML with ``stage1_polygon`` applied (what the runs get)."""
        import yaml

        if self.stage1_polygon == "conservative":
            return self.stage1
        import dataclasses

        from drake_handmpc.walking.planner import stage1_config_class

        data = yaml.safe_load(self.stage1) or {}
        stage1 = data.setdefault("mpc", {})
        kind = stage1_config_class(stage1.get("kind", "lipm_mpc"), "case.stage1: mpc.kind")
        if "support_polygon_scale" not in {f.name for f in dataclasses.fields(kind)}:
            return self.stage1  # a kind that plans in the real foot already
        stage1["support_polygon_scale"] = REAL_POLYGON_SCALE
        return yaml.safe_dump(data, default_flow_style=True).strip()

    @classmethod
    def from_params(cls, params) -> PushRecoveryCase:
        """The case from its dict (what a sweep worker receives); validated.

        Raises:
            ConfigError: an unknown or invalid field.
        """
        if isinstance(params, cls):
            return params.validate()
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise ConfigError(f"case fields {unknown} are unknown; known: {sorted(known)}")
        values = dict(params)
        if "push_direction_xy" in values:
            values["push_direction_xy"] = tuple(float(v) for v in values["push_direction_xy"])
        return cls(**values).validate()


def direction_from_angle(angle_deg: float) -> tuple[float, float]:
    """Unit (x, y) of a push direction given by its angle from +x toward +y, degrees.

    90 degrees is toward the wall. Components are rounded to 12 digits so that
    the same angle gives bit-identical case content (and case id) everywhere.
    """
    angle = math.radians(require_finite_scalar("angle_deg", angle_deg))
    x, y = round(math.cos(angle), 12), round(math.sin(angle), 12)
    norm = math.hypot(x, y)
    return (x / norm + 0.0, y / norm + 0.0)  # + 0.0 turns -0.0 into 0.0


def make_push_case(*, plant: str = "lipm", recovery_steps: int = 1, gait_phase: float = 0.5,
                   push_direction_xy: Sequence[float] = TOWARD_WALL_XY,
                   push_duration_s: float = 0.1, hand_enabled: bool = True, seed: int = 0,
                   settle_s: float | None = None, force_min_n: float = 0.0,
                   force_max_n: float = 800.0, force_tol_n: float = 5.0, mu: float = 1.0,
                   foot_clearance_m: float = FOOT_CLEARANCE_M,
                   gait: GaitConfig | None = None, stage1: str = "{}",
                   stage1_polygon: str = "conservative", overrides: str = "{}",
                   monotonic_grid_points: int = MONOTONIC_GRID_POINTS) -> PushRecoveryCase:
    """A validated case with the wall distance and push onset derived from their labels.

    Args:
        plant: ``"lipm"`` or ``"humanoid"``.
        recovery_steps: wall-distance label (recovery steps before hand contact).
        gait_phase: fraction of the stride at push onset, in [0, 1).
        push_direction_xy: push direction (x, y) in world, normalized here.
        push_duration_s: fixed push duration, s.
        hand_enabled: whether the hand may make a contact.
        seed: the run's random seed.
        settle_s: time after the push within which a fall counts, s; None: the
            protocol's (:func:`protocol_settle_s`).
        force_min_n, force_max_n, force_tol_n: bisection range and tolerance, N.
        mu: wall friction coefficient.
        foot_clearance_m: footstep distance kept from the wall, m.
        gait: the gait (default GaitConfig(), what the closed loops run).
        stage1: ``mpc`` / ``contact_planner`` fields for both plants, YAML text.
        stage1_polygon: "conservative" or "real" (see :class:`PushRecoveryCase`).
        overrides: ``whole_body`` / ``hand`` fields of every run, YAML text.
        monotonic_grid_points: the coarse grid's size below the bracket.
    """
    direction = require_finite_array("push_direction_xy", push_direction_xy, (2,))
    norm = float(np.linalg.norm(direction))
    if norm < 1e-9:
        raise ConfigError(f"push_direction_xy={push_direction_xy!r} must be non-zero")
    direction = tuple(float(v) for v in direction / norm)
    wall_y = wall_y_for_recovery_steps(recovery_steps, gait, foot_clearance_m)
    wall_side = plant_wall_side(plant)
    start = round(push_start_for_phase(gait_phase, wall_side, gait), 12)
    if settle_s is None:
        settle_s = round(protocol_settle_s(start, push_duration_s, wall_side, gait), 12)
    return PushRecoveryCase(
        plant=plant, recovery_steps=int(recovery_steps), wall_y_m=round(wall_y, 12),
        foot_clearance_m=float(foot_clearance_m), gait_phase=float(gait_phase),
        push_start_s=start,
        push_direction_xy=direction, push_duration_s=float(push_duration_s),
        hand_enabled=bool(hand_enabled), seed=int(seed), settle_s=float(settle_s),
        force_min_n=float(force_min_n), force_max_n=float(force_max_n),
        force_tol_n=float(force_tol_n), mu=float(mu), stage1=str(stage1),
        overrides=str(overrides), wall_side=wall_side, stage1_polygon=str(stage1_polygon),
        monotonic_grid_points=int(monotonic_grid_points),
    ).validate()


# --------------------------------------------------------------------------- one push


def simulate_push(case: PushRecoveryCase, force_n: float) -> dict:
    """Runs the case's closed loop once with a push of ``force_n`` newtons.

    Returns:
        ``{"fell": bool, "force_n", "impulse_ns", "steps_toward_wall", "footsteps",
        "contact_time_s", "chosen_contact", "max_hand_force_n", "fall_time_s",
        "sim_time_s"}``: a fallen run stops ``falls.FALL_STOP_MARGIN_S`` after its
        fall (``sim_time_s`` says where it ended, ``fall_time_s`` when it fell);
        ``steps_toward_wall`` counts the recovery steps toward the wall before the
        hand's first contact (over the whole run when there was none) and
        ``footsteps`` lists every touchdown from the push on with its width and
        whether it is at a step limit (:func:`stepping_record`); the last four may
        be None when the plant does not report them.
        Also ``within_limits`` (the recovery rule of
        :func:`~drake_handmpc.running.push_limits.recovery_verdict`), ``violations``,
        ``limit_reason`` and ``limit_events`` (:func:`~drake_handmpc.running.push_limits.
        classify_limit`) and ``signals``, the recorded signals they are computed from.

    Raises:
        ConfigError: an invalid case or force.
    """
    case = case.validate()
    force = require_nonnegative("force_n", force_n)
    PushConfig(force_n=force, start_s=case.push_start_s, duration_s=case.push_duration_s,
               direction=list(case.push_direction_xy)).validate("push")  # names a bad force
    stepping = {"wall_side": case.wall_side, "wall_y_m": case.wall_y_m,
                "foot_clearance_m": case.foot_clearance_m, "push_start_s": case.push_start_s}
    scenario = case_scenario(case, force)
    result = run_closed_loop(scenario)
    summary, log, signals = result["summary"], result["log"], result["signals"]
    normal = only_surface(scenario.surfaces, "wall").rotation_WA()[:2, 0]
    touchdowns = touchdowns_from_log(log, -normal)
    contact_time = summary.get("contact_time_s")
    contact_time = None if contact_time is None or contact_time < 0.0 else contact_time
    record = stepping_record(touchdowns, contact_time_s=contact_time, **stepping)
    return {
        "fell": bool(summary["fell"]),
        "force_n": force,
        "impulse_ns": force * case.push_duration_s,
        **record,
        "contact_time_s": contact_time,
        "chosen_contact": summary.get("chosen_contact") or None,
        "max_hand_force_n": summary.get("max_hand_force_n"),
        "fall_time_s": summary.get("fall_time_s"),
        "sim_time_s": summary.get("sim_time_s"),
        **_judged(signals),
    }


def _judged(signals: dict) -> dict:
    """A run's recovery verdict and limit reason (``running.push_limits``), with its signals."""
    verdict = push_limits.recovery_verdict(signals)
    limit = push_limits.classify_limit(signals)
    return {"within_limits": verdict["within_limits"], "violations": verdict["violations"],
            "limit_reason": limit["reason"], "limit_events": limit["events"],
            "signals": signals}


def case_scenario(case: PushRecoveryCase, force_n: float):
    """The closed-loop Scenario of a case on its plant: the shipped scenario of
    ``case_yaml.CASE_SCENARIOS`` (the humanoid's demo, the reduced model's ``lipm_push``) with the
    case's Stage-1 fields, wall distance and clearance, push, hand switch, friction and
    seed.

    The case is written in the frame of the reduced model, wall on the robot's left
    (+y); a scenario's wall may face the robot from either side, so the case's
    lateral axis is mapped onto the wall's inward direction ``-n`` (``n`` the wall's
    outward normal): the push direction ``(d_x, d_y)`` becomes ``d_x x + d_y (-n)`` and
    the wall surface is moved along ``n`` to lie ``wall_y_m`` from the origin
    (:func:`~drake_handmpc.environment.place_wall`; the along-wall position is kept). The
    gait phase counts from the first lift-off of the wall-side foot on both plants
    (``case.push_start_s``): with the shipped demo (wall on the right, left stance first)
    that is the first lift-off, at 1.0 s.

    Raises:
        ConfigError: the scenario's gait maps ``wall_y_m`` to another recovery-step
            label than the case's, or (humanoid) the run would be shorter than the fall
            window.
    """
    from drake_handmpc.environment import only_surface, place_wall
    from drake_handmpc.scenarios.scenario import load_scenario
    from drake_handmpc.stations.station import min_run_after_push_s

    text = merged_text(case.stage1_text(), case.overrides)
    scenario = load_scenario(scenario_name=CASE_SCENARIOS[case.plant], scenario_text=text)
    steps = recovery_steps_allowed(case.wall_y_m, scenario.gait, case.foot_clearance_m)
    if steps != case.recovery_steps:
        raise ConfigError(
            f"case.wall_y_m={case.wall_y_m!r} allows {steps} recovery step(s) with the "
            f"{case.plant} scenario's gait, not case.recovery_steps={case.recovery_steps!r}")
    if case.settle_s < min_run_after_push_s(case.plant):
        raise ConfigError(f"case.settle_s={case.settle_s!r} must be >= "
                          f"{min_run_after_push_s(case.plant)} s for the {case.plant}'s fall "
                          "verdict")
    wall = place_wall(only_surface(scenario.surfaces, "wall"), case.wall_y_m)
    normal = np.round(wall.rotation_WA()[:2, 0], 12) + 0.0  # no 1e-17 noise in the case's log
    wall.foot_clearance_m = float(case.foot_clearance_m)
    wall.friction_mu = float(case.mu)
    for candidate in wall.candidates:
        candidate.mu = float(case.mu)
    dx, dy = case.push_direction_xy
    direction = np.array([1.0, 0.0]) * dx - normal * dy
    scenario.push = PushConfig(force_n=float(force_n), start_s=case.push_start_s,
                               duration_s=case.push_duration_s,
                               direction=[float(v) for v in direction])
    scenario.hand_enabled = bool(case.hand_enabled)
    scenario.simulation.random_seed = int(case.seed)
    scenario.simulation.duration_s = float(case.duration_s)
    return scenario.validate()


def find_max_impulse(case: PushRecoveryCase) -> dict:
    """The largest survived push force and impulse of a case, by bisection on the force,
    in two brackets: survived at all, and recovered within the contact's limits, each
    checked for monotonic survival on a coarse grid below it.

    Both brackets bisect ``[force_min_n, force_max_n]`` down to ``force_tol_n``; the
    second with the rule of :func:`drake_handmpc.running.push_limits.recovery_verdict`
    (no fall, the hand's true normal force within its candidate's limit, slip on at most
    ``MAX_SLIP_FRACTION`` of the contact samples). They share their runs (a force is
    simulated once), so without the hand, where the rules agree, the second costs little.
    After each bisection (:func:`bisect_max_force`) the pushes of
    ``case.monotonic_grid_points`` forces evenly spaced in (``force_min_n``, F*) are run
    too. If one of them fails, the outcome is not monotonic in the force: the bracket is
    moved to [the largest passing force below the lowest failing one, that failing
    force] and bisected again there, so F* is then the largest force passed below every
    failing push seen (``non_monotonic`` True).

    Returns:
        A JSON-ready dict (layout :data:`RESULT_FORMAT`). ``survived`` and
        ``within_limits``: the two brackets, with the same keys: ``max_force_n`` (F*, N),
        ``max_impulse_ns`` (F* T, N s), ``censored`` (the ceiling ``force_max_n`` passed
        and no grid push failed: the true maximum is above it), ``non_monotonic``,
        ``grid`` (the grid's forces and outcomes), ``history`` (every evaluated force and
        outcome, in order), ``at_max`` (the run at F*: steps toward the wall, footsteps,
        contact time, chosen contact, peak hand force, its verdict and signals),
        ``at_failure`` (the run at the smallest failing force, None when censored) and
        ``limit_reason`` (what failed first in it, ``push_limits.classify_limit``; "none"
        when censored); the smallest failing force is ``first_fall_force_n`` in
        ``survived`` and ``first_failure_force_n`` (the smallest force that did not
        recover within limits) in ``within_limits`` (None when censored). Beside them:
        ``plant``, ``recovery_steps``, ``hand_enabled``, ``stage1_polygon``,
        ``push_duration_s`` (T, s), ``force_tol_n``, ``n_simulations`` (distinct runs of
        both) and ``simulated_s`` (their simulated time, s: each fallen run stops at its
        fall plus ``falls.FALL_STOP_MARGIN_S``).

    Raises:
        SweepError: the lower end ``force_min_n`` already falls.
    """
    case = case.validate()
    runs: dict[float, dict] = {}

    def run(force: float) -> dict:
        force = float(force)
        if force not in runs:
            runs[force] = simulate_push(case, force)
        return runs[force]

    def survived(outcome: dict) -> bool:
        return not outcome["fell"]

    def within(outcome: dict) -> bool:
        return bool(outcome["within_limits"])

    survived_bracket = _bracket(case, run, runs, survived, "first_fall_force_n")
    within_bracket = _bracket(case, run, runs, within, "first_failure_force_n")
    return {
        "plant": case.plant,
        "recovery_steps": case.recovery_steps,
        "hand_enabled": case.hand_enabled,
        "stage1_polygon": case.stage1_polygon,
        "push_duration_s": float(case.push_duration_s),
        "force_tol_n": float(case.force_tol_n),
        "n_simulations": len(runs),
        "simulated_s": float(sum(run["sim_time_s"] for run in runs.values()
                                 if run.get("sim_time_s") is not None)),
        "survived": survived_bracket,
        "within_limits": within_bracket,
    }


def _bracket(case: PushRecoveryCase, run, runs: dict[float, dict], passes,
             failing_key: str) -> dict:
    """One bracket of :func:`find_max_impulse`: the bisection of ``passes(run(force))``,
    its monotonicity grid and, where the grid fails, the bisection below the lowest
    failing push, from the runs shared with the other bracket. The smallest failing force
    is recorded under ``failing_key``."""
    value, history = bisect_max_force(lambda force: passes(run(force)), case.force_min_n,
                                      case.force_max_n, case.force_tol_n)
    n = case.monotonic_grid_points
    # Strictly between force_min_n (passed) and F*: none when F* is force_min_n.
    grid_forces = [case.force_min_n + (value - case.force_min_n) * (i + 1) / (n + 1)
                   for i in range(n)] if value > case.force_min_n else []
    grid = []
    for force in grid_forces:
        seen = any(entry["force_n"] == float(force) for entry in history)
        ok = passes(run(force))
        if not seen:
            history.append({"force_n": float(force), "survived": ok})
        grid.append({"force_n": float(force), "survived": ok})
    failing = sorted(f for f, outcome in runs.items() if not passes(outcome))
    non_monotonic = bool(failing) and failing[0] < value
    if non_monotonic:
        lowest = failing[0]
        below = max(f for f, outcome in runs.items() if passes(outcome) and f < lowest)
        refined, more = bisect_max_force(lambda force: passes(run(force)), below, lowest,
                                         case.force_tol_n, check_lo=False)
        history.extend(entry for entry in more if entry["force_n"] not in (below, lowest))
        value = refined
        failing = sorted(f for f, outcome in runs.items() if not passes(outcome))
    at_max = dict(runs[float(value)])
    at_max.pop("fell")
    at_failure = dict(runs[failing[0]]) if failing else None
    return {
        "max_force_n": float(value),
        "max_impulse_ns": float(value) * case.push_duration_s,
        failing_key: failing[0] if failing else None,
        "censored": not failing,
        "non_monotonic": non_monotonic,
        "grid": grid,
        "history": history,
        "at_max": at_max,
        "at_failure": at_failure,
        "limit_reason": at_failure["limit_reason"] if at_failure else "none",
    }


def max_impulse_worker(case: dict) -> dict:
    """Sweep worker: a :class:`PushRecoveryCase` as a dict -> :func:`find_max_impulse`'s dict."""
    return find_max_impulse(PushRecoveryCase.from_params(case))


def settings_fingerprint(case: PushRecoveryCase) -> dict:
    """What every case shares and the grid does not say: recorded in the sweep manifest."""
    from drake_handmpc.core.config import MpcConfig, RobotConfig

    return {
        "result_format": RESULT_FORMAT,
        "gait": dataclasses.asdict(GaitConfig()),
        "robot": dataclasses.asdict(RobotConfig()),
        "mpc": dataclasses.asdict(MpcConfig()),
        "plant": case.plant,
    }




RESULT_FORMAT = 2
"""The layout of :func:`find_max_impulse`'s dict, recorded in the sweep manifest: a run
folder written with another layout is refused on resume (rerun it with ``--restart``)."""

WORKER = "drake_handmpc.sweeps.push:max_impulse_worker"
"""The sweep-runner worker every push experiment uses."""
