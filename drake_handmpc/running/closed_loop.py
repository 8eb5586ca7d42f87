"""The closed loop of a ``task: demo`` scenario on either plant (``plant: humanoid``:
Stage 1, Stage 2 and the whole-body controller on the humanoid; ``plant: lipm``: Stage 1
and the hand planner on the reduced model), pushed toward the wall; one run and its summary.

:func:`run_closed_loop` is the one entry point every caller uses (``drake-handmpc demo``
and ``lipm-push``, the push sweeps, the tests). It simulates the scenario with
:func:`drake_handmpc.running.simulation.simulate` and condenses the log with
:func:`summarize` into a summary of plain Python values (JSON-ready), one meaning per key
on both plants (a key one plant cannot give is null on the other, as said below).
"IN_CONTACT samples" are the logged samples at which the hand planner's mode was
IN_CONTACT; every metric is computed up to ``fall_time_s`` except the solver and planner
counts, which are the whole run's (it goes on 0.2 s past a fall):

- ``fell`` / ``fall_time_s`` / ``fall_reason``: the station's fall definition (humanoid:
  :mod:`drake_handmpc.stations.falls`; reduced: the LipmPlant's latched capture-point and
  body-clearance criterion), judged over the whole run (a fall before the push counts
  too); the run stops ``falls.FALL_STOP_MARGIN_S`` after the fall (``sim_time_s`` says
  where); ``fall_bodies`` (humanoid, a body-contact fall): the body groups touching at
  the fall's first sample (``falls.FALL_BODY_GROUPS``: "head", "torso", ...), else null;
  ``error``: what stopped the simulator (null when nothing did);
- ``scenario``, ``hand_enabled``, ``push_force_n``, ``push_start_s``, ``push_duration_s``,
  ``push_impulse_ns`` (force times duration, N s): the run's settings;
- ``chosen_contact``: the name of the first candidate the planner chose (null if none);
  ``contacts_used``: the names of every candidate it chose, sorted;
  ``mode_sequence``: the hand modes visited, repeats merged;
- ``contact_time_s``: first IN_CONTACT sample (null if never); ``release_time_s``: first
  sample the mode became RELEASING (null if never); ``contact_episodes``: how many times
  it became IN_CONTACT; ``in_contact_s``: time spent IN_CONTACT, s; ``contact_onsets``:
  how many times the hand touched (humanoid: counted from the true contact force at
  every control tick; reduced: the kinematic hand's contact flag rising);
- ``max_hand_force_n``: the largest norm of the true (applied) hand force over the
  IN_CONTACT samples, N (null when there were none: with the hand disabled);
  ``max_hand_normal_force_n``: the largest component of that force along the chosen
  candidate's normal over the same samples, N; ``max_planned_hand_force_n`` and
  ``max_planned_hand_normal_force_n``: the same of the planned force;
  ``hand_unplanned_force_max_n``: the largest true hand force norm outside IN_CONTACT,
  N: the hand striking the wall unplanned, and also the release's unloading (RELEASING)
  and a touch before the planner's next tick enters IN_CONTACT, reported, never folded
  into the former;
- ``slip_fraction``: the share of loaded IN_CONTACT samples (the true force's component
  along the chosen candidate's normal above ``push_limits.LOADED_N``, as the recovery
  rule counts them) at which the hand slipped (humanoid: slip speed above
  ``SLIP_SPEED_MPS``, from point contacts only: with hydroelastic hand contact no slip is
  measured; reduced: its force on the friction pyramid's face), null without such
  samples; ``slip_ticks`` (reduced only): the kinematic hand's update ticks on which the
  surface limited its force (its friction or its normal-force limit);
- ``hand_force_rms_error_n``: RMS of the true minus the planned normal hand force over
  the IN_CONTACT samples from ``FORCE_SETTLE_S`` after each contact onset, N (null
  without such samples); ``hand_force_rms_error_measured_n`` (humanoid only): RMS of
  |measured - planned| force over the same samples, N (includes the sensor's noise);
- ``hand_normal_force_max_over_limit``: the largest true normal hand force over the
  IN_CONTACT samples divided by the chosen candidate's ``max_normal_force_n`` (null
  without contact); ``hand_force_over_limit_samples`` counts the samples above
  ``HAND_FORCE_LIMIT_WARNING_RATIO`` times that limit, and ``warnings`` says so in words;
- ``hand_tangential_over_normal_max``: over the tracked samples, the largest ratio of the
  true force's tangential part to its normal part, to compare with ``hand_cone_mu``, the
  largest friction coefficient of the candidates used over those samples;
  ``hand_pulls``: the normal force went below -1 N;
  ``hand_slip_speed_max_mps`` (humanoid only): the largest slip speed the contact results
  report for the hand over those samples, m/s;
- ``recovered_within_limits``: the push sweeps' rule (no fall, the true normal hand force
  within its candidate's limit, slip on at most 5 % of the loaded contact samples, no arm
  link inside a surface; :mod:`drake_handmpc.running.push_limits`), and ``limit_reason``,
  what failed first when it did not ("none" when it did); ``arm_surface_gap_min_m``
  (humanoid; null on the reduced model): the smallest gap between an upper arm or forearm
  and a surface up to the fall, m, negative when a link is inside one (the arm links have
  no collision geometry, :mod:`drake_handmpc.stations.arm_clearance`);
- ``max_com_y_m``: the largest CoM y, m (world);
- ``mpc_failures``: Stage-1 solves that failed over the run (each tick then re-used the
  previous plan); ``mpc_softened_plans``: Stage-1 plans that needed the softened retry;
  ``mpc_out_of_reach_plans``: plans made on ``mpc.out_of_reach_polygon_scale``'s polygon
  while the hand planner reported the hand out of reach (its latch; 0 with that option
  off);
  ``max_slack_m`` and ``final_slack_m``: max |S| over every plan and over the last one,
  m; ``stage1_terminal``, ``slack_bound_m``, ``solver`` (the Stage-1 planner's own keys),
  ``trigger``, and ``max_slack_before_contact_m``: max |S| over the plans the hand planner
  read before its first contact (the whole run without contact), m;
- ``miqp_solves``, ``planner_last_reason`` (why its last MIQP chose nothing, or the
  error of a malformed plan's force QP; null when it chose), ``force_qp_solves``,
  ``force_qp_infeasible``, ``force_qp_full_cone`` (plans
  solved again in the candidate's full friction cone when none fit the friction margin's):
  the hand planner's counts;
- ``real_time_factor``, ``wall_time_s``, ``sim_time_s``; humanoid only (null on the
  reduced model, which has no whole-body controller): ``qp_failures``,
  ``gravity_fallbacks``, ``hand_feedback_clipped_ticks``, ``arm_clearance_ticks`` (ticks
  with elbow keep-off rows), ``arm_clearance_dropped_ticks`` (ticks whose QP failed with
  them and was solved again without: a fallback), and ``qp_first_failure_time_s``, the
  controller's first failed tick (s; null without one).

:func:`robustness_scenario` loads the shipped robustness cases of the demo scenario
(a slippery candidate next to a grippy one, surfaces rotated by +-30 degrees, no
reachable candidate, a noisy and biased wrist sensor). The library prints nothing.
"""

from __future__ import annotations

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.environment.surface import FOOT_CLEARANCE_M
from drake_handmpc.hand.command import HandMode

FORCE_SETTLE_S = 0.05
"""Force tracking is judged this long after a contact onset (the ramp-in), in seconds."""
HAND_FORCE_LIMIT_WARNING_RATIO = 1.5
"""A true normal hand force above this multiple of the chosen candidate's
``max_normal_force_n`` is flagged (a count and a warning in the summary): the planner
never asks for more than the limit, so a force this far above it is the contact's doing
(a sensor error driving the feedback, a slip, an impact), not the plan."""


def run_closed_loop(scenario=None, *, progress: bool = False, **push_case) -> dict:
    """Simulates one closed-loop scenario on its plant; returns ``{"summary": dict, "log":
    SimulationLog, "signals": dict}``.

    Two ways to call it: ``run_closed_loop(scenario)``, or with the keyword arguments of
    :func:`push_recovery_scenario` (the humanoid push sweeps) instead of a scenario.

    Args:
        scenario: a validated :class:`drake_handmpc.scenarios.scenario.Scenario` with
            ``task: demo`` on either plant (``hand_enabled: false`` is the stepping-only
            run).
        progress: show a tqdm bar on stderr.
        push_case: keyword arguments of :func:`push_recovery_scenario` (only without
            ``scenario``).
    Returns:
        dict with ``summary`` (see the module docstring), ``log`` and ``signals``, the
        run's :func:`drake_handmpc.running.push_limits.run_signals` (the summary's
        recovery keys come from them).
    """
    from drake_handmpc.running.simulation import simulate
    from drake_handmpc.stations.station import min_run_after_push_s

    if scenario is None:
        scenario = push_recovery_scenario(**push_case)
    elif push_case:
        raise ConfigError(f"run_closed_loop: pass a scenario or {sorted(push_case)}, not both")
    scenario = scenario.validate()
    if scenario.task != "demo":
        raise ConfigError(f"task={scenario.task!r}: the closed loop runs task 'demo'")
    push_end = scenario.push.start_s + scenario.push.duration_s
    after_push_s = min_run_after_push_s(scenario.plant)  # the station's fall verdict needs it
    if after_push_s > 0.0 and scenario.push.force_n > 0.0 and (
            scenario.simulation.duration_s < push_end + after_push_s - 1e-9):
        raise ConfigError(
            f"simulation.duration_s={scenario.simulation.duration_s!r} must reach "
            f"{after_push_s} s past the push's end ({push_end} s) for the {scenario.plant} "
            "station's fall verdict (drake_handmpc.stations.station.MIN_RUN_AFTER_PUSH_S)")
    from drake_handmpc.running import push_limits

    log = simulate(scenario, progress=progress)
    signals = push_limits.run_signals(scenario, log)
    return {"summary": summarize(scenario, log, signals), "log": log, "signals": signals}


def contact_onsets(hand_mode: np.ndarray) -> np.ndarray:
    """Indices where ``hand_mode`` becomes IN_CONTACT (a sample equal to it after one that
    is not, or the first sample)."""
    in_contact = np.asarray(hand_mode).round() == HandMode.IN_CONTACT
    previous = np.concatenate([[False], in_contact[:-1]])
    return np.flatnonzero(in_contact & ~previous)


def force_tracking_mask(times_s: np.ndarray, hand_mode: np.ndarray,
                        settle_s: float = FORCE_SETTLE_S) -> np.ndarray:
    """(T,) bool: IN_CONTACT samples at least ``settle_s`` seconds after their onset."""
    times_s = np.asarray(times_s, dtype=float)
    in_contact = np.asarray(hand_mode).round() == HandMode.IN_CONTACT
    onset_time = np.full(len(times_s), np.inf)
    current = np.inf
    for k in range(len(times_s)):
        if in_contact[k]:
            if k == 0 or not in_contact[k - 1]:
                current = times_s[k]
            onset_time[k] = current
    return in_contact & (times_s - onset_time >= settle_s - 1e-9)


def summarize(scenario, log, signals: dict | None = None) -> dict:
    """The run's summary (module docstring) from its scenario and SimulationLog, on either
    plant; every metric is computed up to the fall (``log.until_fall()``). ``signals``:
    the run's ``push_limits.run_signals``, computed here when not given."""
    from drake_handmpc.running import push_limits
    from drake_handmpc.running.run_folder import fall_time_or_none
    from drake_handmpc.stations.falls import fall_bodies

    full_log = log
    log = log.until_fall()
    times = np.asarray(log.times_s, dtype=float)
    mode = np.asarray(log.hand_mode if log.hand_mode is not None else [], dtype=float)
    onsets = contact_onsets(mode) if mode.size else np.zeros(0, dtype=int)
    chosen_name = None
    chosen = np.asarray(log.chosen_contact if log.chosen_contact is not None else [],
                        dtype=float)
    picked = chosen[chosen >= 0] if chosen.size else chosen
    names = [c.name for c in scenario.contact_candidates()]
    if picked.size:
        index = int(round(picked[0]))
        if 0 <= index < len(names):
            chosen_name = names[index]
    names_used = sorted({names[int(round(i))] for i in np.unique(picked)
                         if 0 <= int(round(i)) < len(names)})
    true_norm = (np.linalg.norm(np.nan_to_num(log.hand_force_true), axis=1)
                 if times.size and log.hand_force_true is not None else np.zeros(0))
    planned = mode.round() == HandMode.IN_CONTACT if mode.size == true_norm.size else np.zeros(
        true_norm.size, dtype=bool)
    tracking = force_tracking_mask(times, mode) if mode.size else np.zeros(0, dtype=bool)
    contact = contact_metrics(scenario, log, tracking)
    in_contact_s = float(np.sum(mode.round() == HandMode.IN_CONTACT)
                         * scenario.simulation.log_period_s)
    cone = friction_cone_metrics(scenario, log, tracking)
    limit = force_limit_metrics(scenario, log)
    released = (np.flatnonzero((mode[1:].round() == HandMode.RELEASING)
                               & (mode[:-1].round() != mode[1:].round()))
                if mode.size else np.zeros(0, dtype=int))
    slack = log.plan_slack if log.plan_slack is not None and len(log.plan_slack) else None
    return {
        **recovery_keys(signals if signals is not None
                        else push_limits.run_signals(scenario, full_log)),
        "scenario": scenario.name,
        "hand_enabled": bool(scenario.hand_enabled),
        "fell": bool(log.fell),
        "fall_time_s": fall_time_or_none(log.fell, log.fall_time_s),
        "fall_reason": log.fall_reason if log.fell else None,
        "fall_bodies": fall_bodies(full_log),
        "error": log.error or None,
        "push_force_n": float(scenario.push.force_n),
        "push_start_s": float(scenario.push.start_s),
        "push_duration_s": float(scenario.push.duration_s),
        "push_impulse_ns": float(scenario.push.force_n * scenario.push.duration_s),
        "chosen_contact": chosen_name,
        "contacts_used": names_used,
        "mode_sequence": mode_sequence(mode),
        "contact_time_s": float(times[onsets[0]]) if len(onsets) else None,
        "release_time_s": float(times[released[0] + 1]) if released.size else None,
        "contact_episodes": int(len(onsets)),
        "in_contact_s": in_contact_s,
        "max_hand_force_n": float(np.max(true_norm[planned])) if np.any(planned) else None,
        "max_planned_hand_force_n": (
            float(np.max(np.linalg.norm(log.hand_force_desired[planned], axis=1)))
            if np.any(planned) else None),
        "hand_unplanned_force_max_n": (float(np.max(true_norm[~planned]))
                                       if np.any(~planned) else None),
        **contact,
        **cone,
        **limit,
        "slip_ticks": (int(round(float(log.slip_count[-1, 0])))
                       if log.slip_count is not None and len(log.slip_count) else None),
        "max_com_y_m": float(np.max(log.com[:, 1])) if len(log.com) else None,
        "sim_time_s": float(log.sim_time_s),
        "wall_time_s": float(log.wall_time_s),
        "real_time_factor": float(log.real_time_factor),
        "hand_feedback_clipped_ticks": _int_or_none(log.hand_feedback_clipped_ticks),
        "arm_clearance_ticks": _int_or_none(log.arm_clearance_ticks),
        "arm_clearance_dropped_ticks": _int_or_none(log.arm_clearance_dropped_ticks),
        "qp_failures": _int_or_none(log.qp_failures),
        "gravity_fallbacks": _int_or_none(log.gravity_fallbacks),
        "qp_first_failure_time_s": log.qp_first_failure_time_s,
        "mpc_failures": _int_or_none(log.mpc_failures),
        "mpc_softened_plans": (int(np.sum(log.plan_softened))
                               if log.plan_softened is not None else None),
        "mpc_out_of_reach_plans": (int(np.sum(log.plan_out_of_reach))
                                   if log.plan_out_of_reach is not None else None),
        "max_slack_m": float(np.max(np.abs(slack))) if slack is not None else None,
        "final_slack_m": float(np.max(np.abs(slack[-1]))) if slack is not None else None,
        "miqp_solves": int(log.hand_planner_miqp_solves),
        "planner_last_reason": log.hand_planner_last_reason or None,
        "force_qp_solves": _int_or_none(log.hand_planner_force_solves),
        "force_qp_infeasible": _int_or_none(log.hand_planner_force_infeasible),
        "force_qp_full_cone": _int_or_none(log.hand_planner_force_full_cone),
        **stage1_keys(scenario.mpc, scenario.contact_planner,
                      getattr(log, "max_slack_before_contact_m", float("nan"))),
    }


def _int_or_none(value):
    return None if value is None else int(value)


def mode_sequence(modes) -> list[str]:
    """The logged ``hand_mode`` samples as the list of modes visited, repeats merged."""
    names = []
    for value in np.asarray(modes, dtype=float).reshape(-1):
        name = HandMode(int(round(value))).name
        if not names or names[-1] != name:
            names.append(name)
    return names


def recovery_keys(signals: dict) -> dict:
    """``recovered_within_limits`` and ``limit_reason``: the push sweeps' recovery rule and
    limit classifier (:mod:`drake_handmpc.running.push_limits`) applied to a run's
    signals; and ``arm_surface_gap_min_m``, the smallest gap between an arm link and a
    surface up to the fall (m, negative: inside it; null on the reduced model)."""
    from drake_handmpc.running import push_limits

    return {"recovered_within_limits": push_limits.recovery_verdict(signals)["within_limits"],
            "limit_reason": push_limits.classify_limit(signals)["reason"],
            "arm_surface_gap_min_m": signals["arm_surface_gap_min_m"]}


def stage1_keys(mpc, planner, max_slack_before_contact_m) -> dict:
    """The summary keys that say how Stage 1 and the hand trigger ran: the Stage-1
    planner's own (``summary_keys()``: the LIPM MPC's terminal mode, slack bound, m, and QP
    back end), the trigger, and max |S| over the plans from the start to the first contact
    (m; null without a hand planner)."""
    value = float(max_slack_before_contact_m)
    return {
        **mpc.summary_keys(),  # the Stage-1 planner's own keys
        "trigger": planner.trigger,
        "max_slack_before_contact_m": value if np.isfinite(value) else None,
    }


SLIP_SPEED_MPS = 1e-3
"""A hand in contact moving faster than this along the surface slips, m/s."""


def contact_metrics(scenario, log, tracking) -> dict:
    """Touches, normal-force tracking and slip of the hand (module docstring).

    ``contact_onsets``: the hand's touches, counted by the wrist sensor from the true
    contact force at every control tick (``log.hand_touches``), to compare with the
    planned IN_CONTACT episodes; ``hand_force_rms_error_n``: RMS of the true normal
    force minus the planned normal force over the ``tracking`` samples, N (null without
    any); ``hand_force_rms_error_measured_n``: the same for the measured force vector
    minus the planned one, N; ``max_hand_normal_force_n`` and
    ``max_planned_hand_normal_force_n``: the largest true and planned force components
    along the chosen candidate's normal over the IN_CONTACT samples, N (null without
    any); ``slip_fraction``: the share of IN_CONTACT samples with a
    loaded contact (``push_limits.loaded_samples``) whose slip speed
    exceeds SLIP_SPEED_MPS (null without such samples).
    """
    touches = np.asarray(log.hand_touches if log.hand_touches is not None else [], dtype=float)
    result = {"contact_onsets": int(round(touches[-1])) if touches.size else None,
              "hand_force_rms_error_n": None, "hand_force_rms_error_measured_n": None,
              "max_hand_normal_force_n": None, "max_planned_hand_normal_force_n": None,
              "slip_fraction": None}
    chosen = _chosen_candidates(scenario, log)
    if chosen is None:
        return result
    mode, index, valid, candidates = chosen
    normals = np.array([c.normal for c in candidates], dtype=float)
    normal = np.zeros((mode.size, 3))
    normal[valid] = normals[index[valid]]
    true = np.nan_to_num(np.asarray(log.hand_force_true, dtype=float))
    desired = np.asarray(log.hand_force_desired, dtype=float)
    in_contact = (mode.round() == HandMode.IN_CONTACT) & valid
    if np.any(in_contact):
        # The normal components, along each sample's chosen candidate's normal, N.
        result["max_hand_normal_force_n"] = float(np.max(
            np.sum(true[in_contact] * normal[in_contact], axis=1)))
        result["max_planned_hand_normal_force_n"] = float(np.max(
            np.sum(desired[in_contact] * normal[in_contact], axis=1)))
    judged = np.asarray(tracking, dtype=bool) & valid
    if np.any(judged):
        error_n = np.sum((true[judged] - desired[judged]) * normal[judged], axis=1)
        result["hand_force_rms_error_n"] = float(np.sqrt(np.mean(error_n ** 2)))
        if log.hand_force_measured is not None:
            error = np.asarray(log.hand_force_measured, dtype=float)[judged] - desired[judged]
            result["hand_force_rms_error_measured_n"] = float(
                np.sqrt(np.mean(np.sum(error ** 2, axis=1))))
    slipping = np.asarray(log.hand_slipping if log.hand_slipping is not None else [],
                          dtype=float)
    from drake_handmpc.running.push_limits import loaded_samples

    loaded = loaded_samples((mode.round() == HandMode.IN_CONTACT) & valid,
                            np.sum(true * normal, axis=1))
    if slipping.size == mode.size and np.any(loaded):
        result["slip_fraction"] = float(np.mean(slipping[loaded] > 0.5))
    return result


def _chosen_candidates(scenario, log):
    """``(hand_mode, chosen index, index valid, candidates)`` per logged sample, or None
    when the log has no hand mode, no chosen-contact column of its length, or the
    scenario no candidate."""
    if log.hand_mode is None or log.chosen_contact is None:
        return None
    mode = np.asarray(log.hand_mode, dtype=float)
    chosen = np.asarray(log.chosen_contact, dtype=float)
    candidates = scenario.contact_candidates()
    if not mode.size or chosen.size != mode.size or not candidates:
        return None
    index = np.round(chosen).astype(int)
    return mode, index, (index >= 0) & (index < len(candidates)), candidates


def force_limit_metrics(scenario, log) -> dict:
    """The true normal hand force against the chosen candidate's limit over the IN_CONTACT
    samples (module docstring): the largest ratio (null without contact), the count of
    samples above ``HAND_FORCE_LIMIT_WARNING_RATIO`` and the ``warnings`` list."""
    result = {"hand_normal_force_max_over_limit": None, "hand_force_over_limit_samples": 0,
              "warnings": []}
    chosen = _chosen_candidates(scenario, log)
    if chosen is None:
        return result
    mode, index, valid, candidates = chosen
    judged = (mode.round() == HandMode.IN_CONTACT) & valid
    if not np.any(judged):
        return result
    normals = np.array([c.normal for c in candidates])
    limits = np.array([c.max_normal_force for c in candidates], dtype=float)
    force = np.nan_to_num(np.asarray(log.hand_force_true, dtype=float)[judged])
    f_n = np.sum(force * normals[index[judged]], axis=1)
    ratio = f_n / limits[index[judged]]
    over = int(np.sum(ratio > HAND_FORCE_LIMIT_WARNING_RATIO))
    result["hand_normal_force_max_over_limit"] = float(np.max(ratio))
    result["hand_force_over_limit_samples"] = over
    if over:
        worst = int(np.argmax(ratio))
        name = candidates[index[judged][worst]].name
        result["warnings"].append(
            f"true normal hand force reached {f_n[worst]:.0f} N, {ratio[worst]:.1f}x the "
            f"limit {limits[index[judged]][worst]:.0f} N of candidate {name!r} "
            f"({over} sample(s) above {HAND_FORCE_LIMIT_WARNING_RATIO}x)")
    return result


def friction_cone_metrics(scenario, log, mask) -> dict:
    """Friction-cone use and slip of the hand over the ``mask`` samples (see the module
    docstring); null when no sample is judged."""
    result = {"hand_tangential_over_normal_max": None, "hand_cone_mu": None,
              "hand_slip_speed_max_mps": None, "hand_pulls": False}
    mask = np.asarray(mask, dtype=bool)
    chosen = np.asarray(log.chosen_contact if log.chosen_contact is not None else [],
                        dtype=float)
    if not np.any(mask) or chosen.size != mask.size:
        return result
    candidates = scenario.contact_candidates()
    index = np.round(chosen[mask]).astype(int)
    valid = (index >= 0) & (index < len(candidates))
    if not np.any(valid):
        return result
    normals = np.array([c.normal for c in candidates])
    mus = np.array([c.mu for c in candidates])
    force = np.nan_to_num(np.asarray(log.hand_force_true, dtype=float)[mask][valid])
    normal = normals[index[valid]]
    f_n = np.sum(force * normal, axis=1)
    tangential = np.linalg.norm(force - f_n[:, None] * normal, axis=1)
    loaded = f_n > 1.0  # ratios of a near-zero normal force say nothing, N
    ratio = tangential[loaded] / f_n[loaded]
    result["hand_tangential_over_normal_max"] = float(ratio.max()) if ratio.size else None
    result["hand_cone_mu"] = float(np.max(mus[index[valid]]))
    result["hand_pulls"] = bool(np.any(f_n < -1.0))
    slip = np.asarray(log.hand_slip_speed if log.hand_slip_speed is not None else [],
                      dtype=float)
    if slip.size == mask.size:
        result["hand_slip_speed_max_mps"] = float(np.max(slip[mask]))
    return result


ROBUSTNESS_CASES = ("low_friction", "rotated", "unreachable", "sensor_noise")
"""The robustness cases, each a shipped scenario ``default_<case>`` (in ``default.yaml``,
where each one's values are explained)."""


def robustness_scenario(case: str, *, duration_s: float | None = None,
                        random_seed: int | None = None, noise_std_n: float | None = None,
                        bias_n=None):
    """The shipped robustness scenario ``default_<case>``: the demo with only its
    candidates or its wrist sensor changed.

    Cases: ``low_friction`` (a slippery patch next to a grippy one, a push with a
    component along the wall), ``rotated`` (two candidates on surfaces rotated by +-30
    degrees), ``unreachable`` (two candidates out of reach) and ``sensor_noise`` (a noisy,
    biased wrist sensor). ``duration_s`` (s), ``random_seed``, the sensor noise
    ``noise_std_n`` per axis (N) and bias ``bias_n`` (3,) in world (N) replace the
    scenario's own when given.
    """
    from drake_handmpc.scenarios.scenario import load_scenario

    if case not in ROBUSTNESS_CASES:
        raise ConfigError(f"case={case!r} must be one of {ROBUSTNESS_CASES}")
    scenario = load_scenario(None, f"default_{case}")
    simulation = scenario.simulation
    if random_seed is not None:
        simulation.random_seed = int(random_seed)
    if noise_std_n is not None:
        simulation.hand_force_noise_std_n = float(noise_std_n)
    if bias_n is not None:
        simulation.hand_force_bias_n = [float(value) for value in bias_n]
    if duration_s is not None:
        simulation.duration_s = float(duration_s)
    return scenario.validate()


def push_recovery_scenario(*, wall_y_m: float, push, hand_enabled: bool = True,
                           duration_s: float | None = None, seed: int = 0,
                           foot_clearance_m: float = FOOT_CLEARANCE_M, mu: float = 1.0,
                           base=None):
    """The demo scenario moved to a push-sweep cell: the wall plane ``y = wall_y_m``.

    A wall at ``wall_y_m > 0`` stands on the robot's left (its normal -y, the left hand
    reaches), at ``wall_y_m < 0`` on its right (normal +y, the right hand). The demo's
    candidates keep their places in the wall frame, with friction ``mu`` (planner and
    surface: the simulated wall too); footstep centres keep ``foot_clearance_m`` from the
    wall.

    Args:
        wall_y_m: the wall surface's world y, in meters (non-zero).
        push: a :class:`drake_handmpc.core.config.PushConfig` (on the torso).
        hand_enabled: False runs stepping alone.
        duration_s: simulated time, s (default: the push's end + 3 s).
        seed: ``simulation.random_seed``.
        foot_clearance_m: footstep distance kept from the wall, in meters.
        mu: every candidate's friction coefficient, dimensionless.
        base: the scenario to start from (default: the shipped ``default``).
    """
    import copy
    import math

    from drake_handmpc.core.validation import require_finite_scalar
    from drake_handmpc.environment import only_surface
    from drake_handmpc.scenarios.scenario import load_scenario

    wall_y = require_finite_scalar("wall_y_m", wall_y_m)
    if abs(wall_y) < 1e-9:
        raise ConfigError(f"wall_y_m={wall_y_m!r} must be non-zero (the robot stands at y = 0)")
    scenario = copy.deepcopy(base) if base is not None else load_scenario(None, "default")
    scenario.name = f"{scenario.name}_wall{wall_y:+.2f}"
    scenario.hand_enabled = bool(hand_enabled)
    scenario.push = copy.deepcopy(push)
    wall = only_surface(scenario.surfaces, "wall")  # the sweep moves the scenario's wall
    wall.position_m = [0.0, wall_y]
    wall.yaw_rad = -math.pi / 2 if wall_y > 0.0 else math.pi / 2
    wall.foot_clearance_m = float(foot_clearance_m)
    scenario.hand.side = "left" if wall_y > 0.0 else "right"
    wall.friction_mu = float(mu)  # the wall, and the hand against it
    for candidate in wall.candidates:
        candidate.mu = float(mu)
        if candidate.surface_mu > 0.0:
            candidate.surface_mu = float(mu)
    push_end = scenario.push.start_s + scenario.push.duration_s
    scenario.simulation.duration_s = float(duration_s if duration_s is not None
                                           else push_end + 3.0)
    scenario.simulation.random_seed = int(seed)
    return scenario.validate()
