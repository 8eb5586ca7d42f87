"""The one definition of a fall, used by every run, test and experiment.

The robot has fallen when, at any time in the judged window,

1. its pelvis origin is below ``FallCriterion.pelvis_min_height_m`` (0.55 m; nominal
   stance 0.78 m, the deepest squat the controller commands stays above 0.65 m), or
2. a body other than the feet and the hands touches anything (ground or wall): the
   pelvis, thighs, shins, torso and head carry collision geometry for this purpose
   only (the upper body touching the wall is a fall; only the hand may lean on it).

The judged window is the whole run, from t = 0 (a fall before the push counts too) to
its end, and a push-recovery run must last at least ``MIN_JUDGED_AFTER_PUSH_S`` (1 s)
after the push ends (``closed_loop.run_closed_loop`` refuses shorter runs): without the
hand the default demo falls 0.96 s after its push ends. A run the simulator aborts counts
as a fall at the abort time.

Pure functions here; ``systems.scenario_sources.FallMonitor`` evaluates them in a
Diagram.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_handmpc.humanoid import FOOT_BODIES, HAND_BODIES

MIN_JUDGED_AFTER_PUSH_S = 1.0
"""A push-recovery run lasts at least this long after the push ends, in seconds."""


@dataclass(frozen=True)
class FallCriterion:
    """Thresholds of the fall definition (see the module docstring)."""

    pelvis_min_height_m: float = 0.55
    """Pelvis origin height below which the robot counts as fallen, in meters."""
    allowed_contact_bodies: tuple[str, ...] = FOOT_BODIES + HAND_BODIES
    """Robot bodies that may touch the environment."""


def forbidden_contact_bodies(contact_results, plant, robot_body_indices, allowed_indices):
    """Names of robot bodies in contact that are not allowed to be (a sorted list).

    Args:
        contact_results: the plant's ContactResults.
        plant: the MultibodyPlant.
        robot_body_indices: set of the robot's BodyIndex values.
        allowed_indices: set of BodyIndex values allowed to touch (feet, hands).
    """
    names = set()
    for index in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(index)
        for body in (info.bodyA_index(), info.bodyB_index()):
            if body in robot_body_indices and body not in allowed_indices:
                names.add(plant.get_body(body).name())
    return sorted(names)


def fell_from_log(pelvis_height_m, forbidden_contact_flags, times_s=None, window=None):
    """(fell, first_time_s) from logged pelvis heights and forbidden-contact flags.

    Args:
        pelvis_height_m: (T,) pelvis origin heights, in meters.
        forbidden_contact_flags: (T,) 1 where a forbidden body touched something.
        times_s: (T,) sample times, seconds (needed with ``window``).
        window: optional (start_s, end_s) to judge only part of the run.
    Returns:
        (bool, float or None): whether the robot fell and the first time it did.
    """
    criterion = FallCriterion()
    height = np.asarray(pelvis_height_m, dtype=float)
    flags = np.asarray(forbidden_contact_flags, dtype=float)
    bad = (~np.isfinite(height)) | (height < criterion.pelvis_min_height_m) | (flags > 0.5)
    if window is not None:
        t = np.asarray(times_s, dtype=float)
        bad &= (t >= window[0]) & (t <= window[1])
    if not np.any(bad):
        return False, None
    first = int(np.argmax(bad))
    return True, (float(times_s[first]) if times_s is not None else None)
