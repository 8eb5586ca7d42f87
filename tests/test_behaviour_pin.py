"""The pinned short runs are reproduced: a "behaviour unchanged" change really is one.

Fails when any pinned signal of the humanoid's walk, reach and demo or of the reduced
model's push recovery moves by more than 1e-9 (relative to the signal's size), or when a
run's length or a signal's shape changes. See ``tests/behaviour_pin.py`` for the runs and
for how to rewrite the file when a change is meant to alter behaviour.
"""

import numpy as np
import pytest
from behaviour_pin import PIN_FILE, run_all


@pytest.mark.slow
def test_short_runs_match_the_pinned_trajectories():
    with np.load(PIN_FILE) as data:
        pinned = {key: data[key] for key in data.files}
    fresh = run_all()
    assert sorted(fresh) == sorted(pinned)
    worst = {}
    for key, expected in pinned.items():
        actual = fresh[key]
        assert actual.shape == expected.shape, (key, actual.shape, expected.shape)
        scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
        worst[key] = float(np.max(np.abs(actual - expected), initial=0.0)) / scale
    moved = {key: value for key, value in worst.items() if value > 1e-9}
    assert not moved, f"signals moved (max difference / max(1, max |signal|)): {moved}"
