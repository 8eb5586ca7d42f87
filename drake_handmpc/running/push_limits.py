"""When a push counts as recovered, and what failed first when it did not.

A push sweep asks one question per run: did the robot recover? The fall flag alone
answers "did it survive at all"; a run that survives by striking the wall with several
times the force its contact allows, or with the hand sliding along the wall, is no
recovery the paper would count. Two brackets come out of every sweep cell:

- **survived**: the robot did not fall (the plant's fall definition);
- **recovered within limits** (:func:`recovery_verdict`): it did not fall, AND the
  true normal hand force never exceeded its chosen candidate's ``max_normal_force``
  (``HAND_FORCE_LIMIT_RATIO`` = 1.0 times the limit, over the IN_CONTACT samples;
  the humanoid summary's 1.5x warning flag is a separate, looser warning), AND the
  hand slipped on at most ``MAX_SLIP_FRACTION`` (5 %) of its loaded contact samples,
  AND (humanoid) no arm link entered a surface up to the fall
  (:mod:`drake_handmpc.stations.arm_clearance`; the links have no collision geometry).

Every failing run is classified by :func:`classify_limit`, a pure function of the
run's recorded signals (:func:`run_signals`, either plant: a small JSON-ready dict, kept
in the sweep's results). The reasons (:data:`LIMIT_REASONS`) and
the order in which the first is picked:

1. a solver defect whose time is not recorded: ``controller_qp_failure`` (a record
   without the first failed tick's time), ``stage1_failure`` (the walking MPC failed and
   shifted its previous plan, in a plan made at or before the fall);
2. the earliest, by time, of a whole-body QP failure and the physical limits before
   the fall: ``controller_qp_failure`` (the QP failed or fell back to gravity
   compensation, its first failed tick at or before the fall; at one time it comes
   first), ``hand_force_limit`` (the true normal force above the candidate's limit,
   or, in a run that fell, at 99 % of it: the hand gave all the contact allows),
   ``hand_slip`` (slip on more than MAX_SLIP_FRACTION of the contact samples),
   ``torque_limit`` (an actuator held at its torque limit for
   ``TORQUE_SATURATION_MIN_S``; humanoid only), ``arm_in_surface`` (an upper arm or
   forearm inside a wall or box; humanoid only). A collapsing robot's QP often fails
   in the last few hundred milliseconds before the fall, after the limit that started
   the collapse: ordered by time, the QP failure is named only when it came first;
3. the hand at the fall: ``no_feasible_candidate`` (the contact MIQP ran and chose
   nothing), ``hand_not_triggered`` (the hand was never called), ``hand_late`` (it was
   reaching, or touching without load, when the robot fell);
4. ``softened_plan``: Stage 1 needed the softened retry after the push (a warning
   rather than a limit: the default demo recovers with one, so it ranks after the above);
5. the fall itself: ``pelvis_drop`` (humanoid pelvis below its height limit),
   ``body_contact`` (the trunk or another body on the wall or the ground; on the
   reduced model the CoM crossing the wall's body half-plane), ``capture_point`` (the
   reduced model's capture point outside the ZMPs its feet and hand can give),
   ``simulation_error``.

A run that recovered within limits has reason ``none``. Not measured, so never named:
foot slip (the humanoid log has no foot contact slip signal; the reduced model's feet
cannot slip).
"""

from __future__ import annotations

import math

import numpy as np

HAND_FORCE_LIMIT_RATIO = 1.0
"""A recovery within limits keeps the true normal hand force at or below this multiple of
its chosen candidate's ``max_normal_force`` (over the IN_CONTACT samples)."""
HAND_AT_LIMIT_RATIO = 0.99
"""In a run that fell, a normal force at this multiple of the limit counts as the hand
having given all its contact allows (the reduced hand clamps at the limit itself)."""
MAX_SLIP_FRACTION = 0.05
"""A recovery within limits slips on at most this share of its loaded contact samples
(measured on the humanoid demo: 0.9 % at 150 N, 24 % at 240 N)."""
TORQUE_SATURATION_RATIO = 0.999
"""An actuator at this fraction of its torque limit is saturated."""
TORQUE_SATURATION_MIN_S = 0.05
"""A torque limit counts when one actuator stays saturated this long, s (the 150 N demo,
which recovers, saturates a hip for 10-20 ms at a time)."""
ARM_SURFACE_GAP_MIN_M = 0.0
"""A recovery within limits keeps every arm link at least this far from every surface, m
(``stations.arm_clearance``: the links have no collision geometry, so an arm inside a
wall would otherwise pass unseen)."""
LOADED_N = 1.0
"""Contact samples with a true normal force below this, N, carry no load: not judged for
slip, and a hand that touched without load before the fall was late."""

LIMIT_REASONS = (
    "none", "controller_qp_failure", "stage1_failure", "hand_force_limit", "hand_slip",
    "torque_limit", "arm_in_surface", "no_feasible_candidate", "hand_not_triggered", "hand_late",
    "softened_plan", "pelvis_drop", "body_contact", "capture_point", "simulation_error",
)
"""Every reason :func:`classify_limit` can give (module docstring)."""

FALL_REASON_NAMES = {
    "pelvis_low": "pelvis_drop", "body_contact": "body_contact",
    "capture_point": "capture_point", "simulation_error": "simulation_error",
    "non_finite": "simulation_error",
}
"""The plants' ``fall_reason`` words (``falls.FALL_REASONS``,
``stations.lipm_plant.FALL_REASONS``) -> limit reasons."""

_TIMED = ("controller_qp_failure", "hand_force_limit", "hand_slip", "torque_limit",
             "arm_in_surface")
"""The timed events of step 2 of the module docstring; at one time, in this order."""


def recovery_verdict(signals: dict) -> dict:
    """Whether a run survived, and whether it recovered within the contact's limits.

    Args:
        signals: :func:`run_signals` of the run.

    Returns:
        ``{"survived": bool, "within_limits": bool, "violations": [...]}``, the
        violations among ``"fell"``, ``"hand_force_over_limit"`` (max true normal
        force over the limit > HAND_FORCE_LIMIT_RATIO), ``"hand_slip"`` (slip
        fraction > MAX_SLIP_FRACTION) and ``"arm_in_surface"`` (an arm link inside a
        surface: the humanoid's smallest arm gap below ARM_SURFACE_GAP_MIN_M).
    """
    violations = []
    if signals["fell"]:
        violations.append("fell")
    ratio = signals.get("hand_force_ratio_max")
    if ratio is not None and ratio > HAND_FORCE_LIMIT_RATIO:
        violations.append("hand_force_over_limit")
    slip = signals.get("slip_fraction")
    if slip is not None and slip > MAX_SLIP_FRACTION:
        violations.append("hand_slip")
    gap = signals.get("arm_surface_gap_min_m")
    if gap is not None and gap < ARM_SURFACE_GAP_MIN_M:
        violations.append("arm_in_surface")
    return {"survived": not signals["fell"], "within_limits": not violations,
            "violations": violations}


def _before(time_s, limit_s) -> bool:
    return time_s is not None and (limit_s is None or time_s <= limit_s + 1e-9)


def classify_limit(signals: dict) -> dict:
    """What failed first in a run (module docstring), from its recorded signals alone.

    Returns:
        ``{"reason": one of LIMIT_REASONS, "time_s": when (s, None if untimed),
        "events": [{"reason", "time_s"}, ...]}``: every failure event found, in the
        order of the module docstring (a timed QP failure and the physical limits by
        time), the first being ``reason``; ``reason`` is ``"none"`` when the run
        recovered within limits.
    """
    if recovery_verdict(signals)["within_limits"]:
        return {"reason": "none", "time_s": None, "events": []}
    fell = bool(signals["fell"])
    fall_time = signals.get("fall_time_s") if fell else None
    push_start = float(signals.get("push_start_s") or 0.0)
    events: list[dict] = []
    # 1. solver defects up to the fall that have no time (a record without the first
    # failure's time): they cannot be placed, so they come first.
    failure_time = signals.get("controller_failure_time_s")
    timed = []
    if signals.get("controller_failures", 0) > 0:
        if failure_time is None:
            events.append({"reason": "controller_qp_failure", "time_s": None})
        elif _before(failure_time, fall_time):
            timed.append(("controller_qp_failure", failure_time))
    if signals.get("stage1_failures", 0) > 0:
        events.append({"reason": "stage1_failure", "time_s": None})
    # 2. the physical limits and a timed controller failure before the fall, by time.
    over = signals.get("hand_over_limit_time_s")
    at_limit = signals.get("hand_at_limit_time_s")
    if _before(over, fall_time):
        timed.append(("hand_force_limit", over))
    elif fell and _before(at_limit, fall_time):
        timed.append(("hand_force_limit", at_limit))
    slip = signals.get("slip_fraction")
    if slip is not None and slip > MAX_SLIP_FRACTION and _before(
            signals.get("hand_slip_time_s"), fall_time):
        timed.append(("hand_slip", signals["hand_slip_time_s"]))
    torque = signals.get("torque_limit_time_s")
    if fell and _before(torque, fall_time):
        timed.append(("torque_limit", torque))
    arm = signals.get("arm_in_surface_time_s")
    if _before(arm, fall_time):
        timed.append(("arm_in_surface", arm))
    timed.sort(key=lambda item: (item[1], _TIMED.index(item[0])))
    events.extend({"reason": name, "time_s": float(time)} for name, time in timed)
    # 3. the hand at the fall.
    if fell and signals.get("hand_enabled"):
        contact = signals.get("loaded_contact_time_s")
        if not _before(contact, fall_time):
            triggered = signals.get("triggered_time_s")
            if signals.get("no_candidate") and not _before(triggered, fall_time):
                events.append({"reason": "no_feasible_candidate", "time_s": fall_time})
            elif not _before(triggered, fall_time):
                events.append({"reason": "hand_not_triggered", "time_s": fall_time})
            else:
                events.append({"reason": "hand_late", "time_s": fall_time})
    # 4. a softened Stage-1 plan after the push.
    softened = signals.get("softened_time_s")
    if softened is not None and softened >= push_start - 1e-9 and _before(softened, fall_time):
        events.append({"reason": "softened_plan", "time_s": float(softened)})
    # 5. the fall itself.
    if fell:
        name = FALL_REASON_NAMES.get(signals.get("fall_reason") or "", "simulation_error")
        events.append({"reason": name, "time_s": fall_time})
    if not events:  # over a limit without a timed sample: name the violation
        violation = recovery_verdict(signals)["violations"][0]
        events.append({"reason": {"hand_force_over_limit": "hand_force_limit"}.get(
            violation, violation), "time_s": None})
    return {"reason": events[0]["reason"], "time_s": events[0]["time_s"], "events": events}


# --------------------------------------------------------------------------- signals


def _first_time(times, mask) -> float | None:
    mask = np.asarray(mask, dtype=bool)
    return float(times[np.argmax(mask)]) if mask.any() else None


def _first_sustained_time(times, mask, min_duration_s: float) -> float | None:
    """Start time of the first run of True samples lasting at least ``min_duration_s``."""
    mask = np.asarray(mask, dtype=bool)
    start = None
    for k, value in enumerate(mask):
        if value and start is None:
            start = k
        if start is not None and (not value or k == len(mask) - 1):
            end = k if value else k - 1
            if times[end] - times[start] >= min_duration_s - 1e-9:
                return float(times[start])
            start = None
    return None


def _none_if_nan(value) -> float | None:
    return None if value is None or not math.isfinite(float(value)) else float(value)


def loaded_samples(in_contact, normal_force_n) -> np.ndarray:
    """(T,) bool: the contact samples the slip rule judges, ``in_contact`` with a true
    normal force (N, along the chosen candidate's normal) above LOADED_N; the summary's
    ``slip_fraction`` counts the same samples."""
    return np.asarray(in_contact, dtype=bool) & (np.asarray(normal_force_n, dtype=float)
                                                > LOADED_N)


def _hand_signals(times, mode, chosen, force_W, candidates, slipping) -> dict:
    """The hand's part of the signals from per-sample arrays (both plants)."""
    from drake_handmpc.hand.command import HandMode

    mode = np.round(np.asarray(mode, dtype=float)).astype(int)
    out = {"triggered_time_s": _first_time(times, mode != HandMode.IDLE),
           "contact_time_s": _first_time(times, mode == HandMode.IN_CONTACT),
           "loaded_contact_time_s": None,
           "hand_force_ratio_max": None, "hand_over_limit_time_s": None,
           "hand_at_limit_time_s": None, "slip_fraction": None, "hand_slip_time_s": None}
    index = np.round(np.asarray(chosen, dtype=float)).astype(int)
    if not candidates or index.size != mode.size:
        return out
    judged = (mode == HandMode.IN_CONTACT) & (index >= 0) & (index < len(candidates))
    if not judged.any():
        return out
    normals = np.array([np.asarray(c.normal, dtype=float) for c in candidates])
    limits = np.array([float(c.max_normal_force) for c in candidates])
    safe = np.where(judged, index, 0)
    f_n = np.sum(np.nan_to_num(np.asarray(force_W, dtype=float)) * normals[safe], axis=1)
    ratio = np.where(judged, f_n / limits[safe], -np.inf)
    out["hand_force_ratio_max"] = float(np.max(ratio[judged]))
    out["hand_over_limit_time_s"] = _first_time(times, ratio > HAND_FORCE_LIMIT_RATIO)
    out["hand_at_limit_time_s"] = _first_time(times, ratio >= HAND_AT_LIMIT_RATIO)
    loaded = loaded_samples(judged, f_n)
    out["loaded_contact_time_s"] = _first_time(times, loaded)
    if loaded.any():
        slips = loaded & np.asarray(slipping, dtype=bool)
        out["slip_fraction"] = float(np.sum(slips) / np.sum(loaded))
        out["hand_slip_time_s"] = _first_time(times, slips)
    return out


def _rising_edges(flags) -> int:
    """How many times a boolean series becomes true (the first sample counts if true)."""
    flags = np.asarray(flags, dtype=bool)
    return int(np.sum(flags & ~np.concatenate([[False], flags[:-1]]))) if flags.size else 0


def _contact_episodes(hand_mode) -> int:
    """How many times the logged hand mode becomes IN_CONTACT."""
    from drake_handmpc.hand.command import HandMode

    return _rising_edges(np.round(np.asarray(hand_mode, dtype=float)) == HandMode.IN_CONTACT)


def _arm_signals(scenario, plant: str, log, times) -> dict:
    """The humanoid's arm clearance up to the fall (:mod:`drake_handmpc.stations.
    arm_clearance`): the smallest gap between an arm link and a surface, m, and the first
    sample with the arm inside one; both None on the reduced model (it has no arms) and for
    a log without positions."""
    if plant != "humanoid" or log.q is None:
        return {"arm_surface_gap_min_m": None, "arm_in_surface_time_s": None}
    from drake_handmpc.stations.arm_clearance import arm_surface_gaps

    gaps = arm_surface_gaps(log.q, scenario.environment().visual_boxes())
    smallest = float(np.min(gaps)) if gaps.size else math.inf
    return {"arm_surface_gap_min_m": smallest if math.isfinite(smallest) else None,
            "arm_in_surface_time_s": _first_time(times, gaps < ARM_SURFACE_GAP_MIN_M)}


def run_signals(scenario, log) -> dict:
    """The signals :func:`classify_limit` reads, from a run on either plant (its Scenario
    and :class:`~drake_handmpc.running.run_log.SimulationLog`); every per-sample signal
    is judged up to the fall, as the summary is.

    Slip: a loaded IN_CONTACT sample at which the log says the hand slipped
    (``log.hand_slipping``: on the humanoid a slip speed above
    ``closed_loop.SLIP_SPEED_MPS``, the summary's ``slip_fraction`` definition; on the
    reduced model its force cut to the friction pyramid). At the limit: a normal force at
    ``HAND_AT_LIMIT_RATIO`` of the candidate's ``max_normal_force`` (the reduced hand cuts
    it there). Touches: ``log.hand_touches`` (the wrist sensor's count; the kinematic
    hand's contact flag rising); contacts: entries into IN_CONTACT. Softened plans: the
    Stage-1 plans up to the fall that needed the softened retry. Torque limits: the
    humanoid's actuation (None on the reduced model, which has no actuators).
    """
    from drake_handmpc.stations.falls import fall_bodies

    full = log
    log = log.until_fall()
    times = np.asarray(log.times_s, dtype=float)
    fell = bool(full.fell)
    fall_time = _none_if_nan(full.fall_time_s) if fell else None
    push = scenario.push
    slip = np.asarray(log.hand_slipping if log.hand_slipping is not None else [], dtype=float)
    slipping = slip > 0.5 if slip.size == times.size else np.zeros(times.size, bool)
    mode = np.asarray(log.hand_mode if log.hand_mode is not None else [], dtype=float)
    chosen = np.asarray(log.chosen_contact if log.chosen_contact is not None else [],
                        dtype=float)
    force = (log.hand_force_true if log.hand_force_true is not None
             else np.zeros((times.size, 3)))
    softened = ([] if log.plan_softened is None else
                [float(t) for t, s in zip(log.plan_times_s, log.plan_softened, strict=True)
                 if s])
    touches = np.asarray(log.hand_touches if log.hand_touches is not None else [],
                         dtype=float)
    signals = {
        "plant": full.plant,
        "hand_enabled": bool(scenario.hand_enabled),
        "push_start_s": float(push.start_s),
        "push_end_s": float(push.start_s + push.duration_s),
        "fell": fell,
        "fall_time_s": fall_time,
        "fall_reason": full.fall_reason if fell else "",
        "fall_bodies": fall_bodies(full),
        **_hand_signals(times, mode, chosen, force, scenario.contact_candidates(), slipping),
        "no_candidate": bool(full.hand_planner_miqp_solves > 0
                             and full.hand_planner_last_reason),
        "softened_plans": len(softened),
        "softened_time_s": min(softened) if softened else None,
        # Plans on mpc.out_of_reach_polygon_scale's polygon (0 with it off).
        "out_of_reach_plans": (int(np.sum(log.plan_out_of_reach))
                               if log.plan_out_of_reach is not None else 0),
        # Up to the fall: failed Stage-1 plans; the controller's failures (a whole-run
        # count) with the time of its first failed tick.
        "stage1_failures": (int(np.sum(log.plan_failed)) if log.plan_failed is not None
                            else int(full.mpc_failures or 0)),
        "controller_failures": int((full.qp_failures or 0) + (full.gravity_fallbacks or 0)),
        "controller_failure_time_s": full.qp_first_failure_time_s,
        "torque_limit_time_s": None,
        # A clean recovery has one touch per planned contact (both up to the fall).
        "touches": int(round(float(np.max(touches)))) if touches.size else 0,
        "contact_episodes": _contact_episodes(mode),
        **_arm_signals(scenario, full.plant, log, times),
    }
    limits = np.asarray(full.torque_limits_nm if full.torque_limits_nm is not None else [],
                        dtype=float)
    actuation = np.asarray(log.actuation if log.actuation is not None else [], dtype=float)
    if limits.size and actuation.ndim == 2 and actuation.shape[1] == limits.size:
        after_push = times >= push.start_s - 1e-9
        saturated = np.abs(actuation) >= TORQUE_SATURATION_RATIO * limits
        firsts = [_first_sustained_time(times, saturated[:, j] & after_push,
                                        TORQUE_SATURATION_MIN_S)
                  for j in range(limits.size)]
        firsts = [t for t in firsts if t is not None]
        signals["torque_limit_time_s"] = min(firsts) if firsts else None
    return signals
