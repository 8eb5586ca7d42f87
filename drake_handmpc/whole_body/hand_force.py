"""The two clips of the hand force the controller's "feedback" mode applies: the
commanded force's part along the surface kept within a fraction of mu times the measured
normal force (``feedback_cone_fraction``), and a force brought within a candidate's cone
and normal-force limit (the known force of ``feedback_force_in_dynamics``). Forces are ON
the robot, N, world; ``normal`` is the surface's unit normal toward the robot.
"""

import numpy as np


def within_measured_cone(command, measured, normal, mu):
    """``command`` (3,) with its part along the surface (normal ``normal``, toward the
    robot) scaled down to at most ``mu`` times the measured normal force (>= 0), N."""
    command_normal = float(normal @ command)
    return _along_within(command, normal, command_normal, command_normal,
                         mu * max(float(normal @ measured), 0.0))


def within_cone_and_limit(force, normal, mu, max_normal):
    """``force`` (3,) with its normal part (``normal`` toward the robot) clipped to
    ``[0, max_normal]`` and its part along the surface scaled down to at most ``mu``
    times that, N: the force a contact within its candidate's cone and limit gives."""
    force_normal = float(normal @ force)
    clipped = min(max(force_normal, 0.0), max_normal)
    return _along_within(force, normal, force_normal, clipped, mu * clipped)


def _along_within(force, normal, force_normal, normal_part, limit):
    """``normal_part`` along ``normal`` plus ``force``'s part along the surface (its
    normal part ``force_normal`` taken off), scaled down to at most ``limit`` N;
    ``force`` itself when neither changes it."""
    along = force - force_normal * normal
    size = float(np.linalg.norm(along))
    if size <= limit:
        if normal_part == force_normal:
            return force
    else:
        along = (limit / size) * along
    return normal_part * normal + along
