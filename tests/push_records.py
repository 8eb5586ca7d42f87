"""Hand-made push-sweep records in the layout of ``sweeps.push.find_max_impulse``, for the
tests of the tables built from them (the real worker's record has every key used here)."""

from __future__ import annotations

from drake_handmpc.sweeps import make_case


def _at_max(steps_toward_wall: int) -> dict:
    return {"steps_toward_wall": steps_toward_wall, "contact_time_s": None,
            "chosen_contact": None, "footsteps": [],
            "signals": {"hand_force_ratio_max": None, "touches": 0, "contact_episodes": 0,
                        "out_of_reach_plans": 0, "arm_surface_gap_min_m": None}}


def _bracket(impulse_ns: float, failing_key: str, reason: str, steps: int) -> dict:
    return {"max_impulse_ns": impulse_ns, "max_force_n": impulse_ns / 0.1,
            failing_key: impulse_ns / 0.1 + 5.0, "censored": False,
            "non_monotonic": False, "limit_reason": reason, "at_max": _at_max(steps),
            "at_failure": None}


def push_record(case, within_ns: float, survived_ns: float, within_reason: str,
                fall_reason: str = "pelvis_drop", steps_toward_wall: int = 0) -> dict:
    """A finished case: ``within_ns`` recovered within limits, ``survived_ns`` survived at
    all (N s, 0.1 s pushes), the first failure of each named by its reason."""
    sweep_case = make_case(case)
    return {"case_id": sweep_case.case_id, "case": sweep_case.params, "status": "ok",
            "error": None, "duration_s": 30.0, "finished_utc": "2026-01-01T00:00:00Z",
            "result": {"n_simulations": 9, "push_duration_s": 0.1,
                       "survived": _bracket(survived_ns, "first_fall_force_n", fall_reason,
                                            steps_toward_wall),
                       "within_limits": _bracket(within_ns, "first_failure_force_n",
                                                 within_reason, steps_toward_wall)}}
