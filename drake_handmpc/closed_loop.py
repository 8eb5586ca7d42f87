"""The full closed loop (issue 5): Stage 1, Stage 2 and the whole-body controller on the
humanoid next to the wall, pushed toward it; one run and its summary.

:func:`run_closed_loop` is the one entry point every caller uses (``drake-handmpc demo``,
the humanoid push sweeps, the tests). It simulates a ``task: demo`` scenario with
:func:`drake_handmpc.scenario.simulate` and condenses the log into a summary of plain
Python values (JSON-ready):

- ``fell`` / ``fall_time_s``: the fall definition of :mod:`drake_handmpc.falls`, judged
  over the whole run (a fall before the push counts too);
- ``chosen_contact``: the name of the first candidate the planner chose ("" if none);
- ``contact_time_s``: first time the planner was IN_CONTACT (-1 if never);
- ``max_hand_force_n``: the largest norm of the true hand contact force, N;
- ``hand_force_rms_error_n``: RMS of |measured - desired| hand force over the IN_CONTACT
  samples from ``FORCE_SETTLE_S`` after each contact onset, N (0 without such samples);
- ``push_impulse_ns``: push force times duration, N s;
- ``real_time_factor``, ``wall_time_s``, and the solver failure counts.

The library prints nothing.
"""

from __future__ import annotations

import numpy as np

from drake_handmpc.errors import ConfigError

IN_CONTACT = 2
"""The ``hand_mode`` value of Algorithm 1's IN_CONTACT (``HandMode.IN_CONTACT``)."""
FORCE_SETTLE_S = 0.1
"""Force tracking is judged this long after a contact onset (the ramp-in), in seconds."""


def run_closed_loop(scenario, *, progress: bool = False) -> dict:
    """Simulates one closed-loop scenario; returns ``{"summary": dict, "log": SimulationLog}``.

    Args:
        scenario: a validated :class:`drake_handmpc.scenario.Scenario` with ``task: demo``
            (``hand_enabled: false`` is the stepping-only run).
        progress: show a tqdm bar on stderr.
    Returns:
        dict with ``summary`` (see the module docstring) and ``log``.
    """
    from drake_handmpc.scenario import simulate

    scenario = scenario.validate()
    if scenario.task != "demo":
        raise ConfigError(f"task={scenario.task!r}: the closed loop runs task 'demo'")
    log = simulate(scenario, progress=progress)
    return {"summary": summarize(scenario, log), "log": log}


def contact_onsets(hand_mode: np.ndarray) -> np.ndarray:
    """Indices where ``hand_mode`` becomes IN_CONTACT (a sample equal to it after one that
    is not, or the first sample)."""
    in_contact = np.asarray(hand_mode).round() == IN_CONTACT
    previous = np.concatenate([[False], in_contact[:-1]])
    return np.flatnonzero(in_contact & ~previous)


def force_tracking_mask(times_s: np.ndarray, hand_mode: np.ndarray,
                        settle_s: float = FORCE_SETTLE_S) -> np.ndarray:
    """(T,) bool: IN_CONTACT samples at least ``settle_s`` seconds after their onset."""
    times_s = np.asarray(times_s, dtype=float)
    in_contact = np.asarray(hand_mode).round() == IN_CONTACT
    onset_time = np.full(len(times_s), np.inf)
    current = np.inf
    for k in range(len(times_s)):
        if in_contact[k]:
            if k == 0 or not in_contact[k - 1]:
                current = times_s[k]
            onset_time[k] = current
    return in_contact & (times_s - onset_time >= settle_s - 1e-9)


def summarize(scenario, log) -> dict:
    """The run's summary (module docstring) from its scenario and SimulationLog."""
    times = np.asarray(log.times_s, dtype=float)
    mode = np.asarray(log.hand_mode, dtype=float)
    onsets = contact_onsets(mode) if mode.size else np.zeros(0, dtype=int)
    chosen_name = ""
    chosen = np.asarray(log.chosen_contact, dtype=float)
    picked = chosen[chosen >= 0] if chosen.size else chosen
    if picked.size:
        index = int(round(picked[0]))
        if 0 <= index < len(scenario.wall.candidates):
            chosen_name = scenario.wall.candidates[index].name
    names_used = sorted({scenario.wall.candidates[int(round(i))].name for i in np.unique(picked)
                         if 0 <= int(round(i)) < len(scenario.wall.candidates)})
    true_norm = np.linalg.norm(np.nan_to_num(log.hand_force_true), axis=1) if times.size else []
    tracking = force_tracking_mask(times, mode) if times.size else np.zeros(0, dtype=bool)
    if np.any(tracking):
        error = log.hand_force_measured[tracking] - log.hand_force_desired[tracking]
        rms = float(np.sqrt(np.mean(np.sum(error ** 2, axis=1))))
    else:
        rms = 0.0
    in_contact_s = float(np.sum(mode.round() == IN_CONTACT) * scenario.simulation.log_period_s)
    return {
        "scenario": scenario.name,
        "hand_enabled": bool(scenario.hand_enabled),
        "fell": bool(log.fell),
        "fall_time_s": float(log.fall_time_s),
        "error": log.error,
        "push_force_n": float(scenario.push.force_n),
        "push_start_s": float(scenario.push.start_s),
        "push_duration_s": float(scenario.push.duration_s),
        "push_impulse_ns": float(scenario.push.force_n * scenario.push.duration_s),
        "chosen_contact": chosen_name,
        "contacts_used": names_used,
        "contact_time_s": float(times[onsets[0]]) if len(onsets) else -1.0,
        "contact_onsets": int(len(onsets)),
        "in_contact_s": in_contact_s,
        "max_hand_force_n": float(np.max(true_norm)) if len(true_norm) else 0.0,
        "hand_force_rms_error_n": rms,
        "sim_time_s": float(log.sim_time_s),
        "wall_time_s": float(log.wall_time_s),
        "real_time_factor": float(log.real_time_factor),
        "qp_failures": int(log.qp_failures),
        "gravity_fallbacks": int(log.gravity_fallbacks),
        "mpc_failures": int(log.mpc_failures),
    }
