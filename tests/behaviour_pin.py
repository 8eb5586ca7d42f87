"""Short runs whose trajectories are pinned in ``tests/data/behaviour_pin.npz``.

A refactor that says "behaviour unchanged" must leave these runs identical: the humanoid
walking in place, reaching for the wall, and the demo through the push into the hand
contact (the MPC, the contact planner, the hand-force law and the controller all act),
and the reduced model's push recovery with the hand. ``tests/test_behaviour_pin.py``
compares a fresh run with the file.

A change that is meant to alter behaviour rewrites the file, in its own commit, with::

    python tests/behaviour_pin.py --write
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

PIN_FILE = Path(__file__).resolve().parent / "data" / "behaviour_pin.npz"

HUMANOID_RUNS = {
    # name: (shipped scenario, simulated seconds)
    "walk": ("walk_in_place", 1.3),  # past the first lift-off at 1.13 s
    "reach": ("reach", 0.6),
    "demo": ("default", 2.65),  # push at 2.0 s, hand contact at 2.52 s
}
HUMANOID_SIGNALS = ("q", "actuation", "hand_force_desired", "hand_mode", "chosen_contact")
LIPM_PUSH_DURATION_S = 3.0  # push at 1.7 s, contact at about 2.35 s
LIPM_SIGNALS = {"com_state": "com", "com_desired": "com_desired",
                "hand_force": "hand_force_true", "hand_mode": "hand_mode",
                "plan_slack": "plan_slack"}
"""Pinned name (the reduced station's port name) -> SimulationLog field."""


def run_all() -> dict[str, np.ndarray]:
    """Every pinned signal, keyed ``<run>/<signal>``."""
    from drake_handmpc.running.reduced_loop import lipm_push_scenario
    from drake_handmpc.running.simulation import simulate
    from drake_handmpc.scenarios.scenario import load_scenario

    arrays = {}
    for name, (scenario_name, duration_s) in HUMANOID_RUNS.items():
        scenario = load_scenario(None, scenario_name)
        scenario.simulation.duration_s = duration_s
        log = simulate(scenario.validate())
        for signal in HUMANOID_SIGNALS:
            arrays[f"{name}/{signal}"] = np.asarray(getattr(log, signal), dtype=float)
    log = simulate(lipm_push_scenario(duration_s=LIPM_PUSH_DURATION_S))
    for signal, name in LIPM_SIGNALS.items():
        value = np.asarray(getattr(log, name), dtype=float)
        # The pin holds the logger's (T, 1) column of the hand mode.
        arrays[f"lipm_push/{signal}"] = value.reshape(-1, 1) if value.ndim == 1 else value
    return arrays


def write() -> Path:
    PIN_FILE.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(PIN_FILE, **run_all())
    return PIN_FILE


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(__doc__)
    print(f"wrote {write()}")
