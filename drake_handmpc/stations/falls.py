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

A run stops at its fall: :class:`FallStop`, a ``Simulator`` monitor, ends it
``FALL_STOP_MARGIN_S`` (0.2 s) after the first sample that meets the definition, and
summaries, metrics and figures are computed up to the fall time. Every run names why it
fell (``fall_reason``, one of :data:`FALL_REASONS`; None, and null in summaries, for no
fall).

Pure functions here; ``stations.sources.FallMonitor`` evaluates them in a
Diagram. In a diagram of your own, :func:`stop_at_fall` (``drake_handmpc.stop_at_fall``)
puts the same stop on your ``Simulator``, for a ``LipmPlant`` (its latched ``fallen``
output) or a humanoid station (its ``fall_signals`` output).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_handmpc.stations.humanoid import FOOT_BODIES, HAND_BODIES

MIN_JUDGED_AFTER_PUSH_S = 1.0
"""A push-recovery run lasts at least this long after the push ends, in seconds."""

FALL_STOP_MARGIN_S = 0.2
"""A run that fell goes on this long past its fall time, then stops, in seconds.

Long enough that ``log.npz`` shows how the robot starts to go down (in 0.2 s a free
fall drops 0.2 m, the pelvis tips a few tens of degrees) and that the reduced plant's
latch, checked every 10 ms, is logged; short enough that nothing is simulated far outside
what the models mean (before, a fallen humanoid was simulated for seconds on the ground
and the reduced model's CoM ran off by kilometres). Summaries and figures end at the
fall time itself, not at the stop."""

FALL_BODY_GROUPS = ("pelvis", "thigh", "shin", "torso", "head", "other")
"""The forbidden bodies a body-contact fall names (left and right counted as one): the
logged forbidden-contact signal is a code with bit i set while a body of group i touches
(:func:`fall_body_code`, :func:`fall_body_groups`)."""

FALL_REASONS = ("pelvis_low", "body_contact", "simulation_error")
"""Why the humanoid fell: the pelvis below ``FallCriterion.pelvis_min_height_m`` (or a
non-finite pose), a forbidden body touching something, or the simulator aborting the run.
(The reduced plant names its own reasons, ``stations.lipm_plant.FALL_REASONS``.)"""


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


def fall_body_code(names) -> float:
    """The forbidden-contact code of touching body names: bit i set for a body of
    ``FALL_BODY_GROUPS[i]`` (a name containing the group's word; anything else "other");
    0 for none."""
    code = 0
    for name in names:
        group = next((i for i, word in enumerate(FALL_BODY_GROUPS[:-1]) if word in name),
                     len(FALL_BODY_GROUPS) - 1)
        code |= 1 << group
    return float(code)


def fall_body_groups(code: float) -> list[str]:
    """The ``FALL_BODY_GROUPS`` set in a forbidden-contact code, in their order."""
    value = int(round(float(code))) if np.isfinite(code) else 0
    return [group for i, group in enumerate(FALL_BODY_GROUPS) if value & (1 << i)]


def fall_bodies(log) -> list[str] | None:
    """The humanoid's body groups touching at the first sample of a body-contact fall
    (:func:`fall_body_groups` of the logged code there), from a
    ``running.run_log.SimulationLog``; None for another fall, no fall or the reduced
    model (whose body contact is its CoM crossing a clearance line, no code logged)."""
    if not log.fell or log.fall_reason != "body_contact" or log.fall_signals is None:
        return None
    times = np.asarray(log.times_s, dtype=float)
    first = int(np.argmin(np.abs(times - float(log.fall_time_s))))
    return fall_body_groups(np.asarray(log.fall_signals)[first, 1])


def fell_from_log(pelvis_height_m, forbidden_contact_flags, times_s=None, window=None):
    """(fell, first_time_s) from logged pelvis heights and forbidden-contact flags.

    Args:
        pelvis_height_m: (T,) pelvis origin heights, in meters.
        forbidden_contact_flags: (T,) forbidden-contact codes (:func:`fall_body_code`:
            0 for none, >= 1 where a forbidden body touched something).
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


def fall_reason(pelvis_height_m: float, forbidden_contact_flag: float) -> str | None:
    """Which part of the definition one sample meets: "pelvis_low", "body_contact" or None
    for neither (both: "pelvis_low", the first criterion of the module docstring).

    Args:
        pelvis_height_m: pelvis origin height, in meters (non-finite counts as low).
        forbidden_contact_flag: the forbidden-contact code (>= 1 when a forbidden body
            touches something, else 0).
    """
    height = float(pelvis_height_m)
    if not np.isfinite(height) or height < FallCriterion().pelvis_min_height_m:
        return "pelvis_low"
    return "body_contact" if float(forbidden_contact_flag) > 0.5 else None


class FallStop:
    """A ``Simulator`` monitor that ends a run ``margin_s`` after its fall.

    ``fallen(root_context)`` says whether the robot counts as fallen now. It is asked once
    per ``check_period_s`` (None: after every step), after the first step that reaches
    each multiple of it: in a diagram whose steps land on those multiples (a discrete
    plant, periodic loggers) a caller that logs the fall signals at that period finds the
    same first fallen sample as the log (the monitor runs after the step's publish
    events, on the context the loggers saw). Once
    fallen, the monitor returns ``EventStatus.ReachedTermination`` at the first step ending
    at or after ``fall_time_s + margin_s``; ``AdvanceTo`` then returns early and
    :attr:`stopped` is True.

    ``latched=True`` is for a fall flag a discrete update raises (the reduced plant's): the
    flag first shows after the step that began with the update, so the fall time is that
    step's start, the monitor's previous time.

    Attributes:
        fall_time_s: the fall time in seconds, None until the robot fell.
        stopped: whether the monitor ended the run.
    """

    def __init__(self, fallen, system, *, margin_s: float = FALL_STOP_MARGIN_S,
                 check_period_s: float | None = None, latched: bool = False):
        self._fallen = fallen
        self._system = system
        self._margin_s = float(margin_s)
        self._period_s = None if check_period_s is None else float(check_period_s)
        self._latched = bool(latched)
        self._previous_time_s = 0.0
        self._last_tick = None
        self.fall_time_s: float | None = None
        self.stopped = False

    def _due(self, time_s: float) -> bool:
        if self._period_s is None:
            return True
        tick = math.floor(time_s / self._period_s + 1e-6)
        due = tick != self._last_tick
        self._last_tick = tick
        return due

    def __call__(self, root_context):
        from pydrake.systems.framework import EventStatus

        time_s = root_context.get_time()
        if self.fall_time_s is None and self._due(time_s) and self._fallen(root_context):
            self.fall_time_s = self._previous_time_s if self._latched else time_s
        self._previous_time_s = time_s
        if self.fall_time_s is not None and time_s >= self.fall_time_s + self._margin_s - 1e-9:
            self.stopped = True
            return EventStatus.ReachedTermination(
                self._system, f"fell at {self.fall_time_s:.3f} s")
        return EventStatus.Succeeded()


def stop_at_fall(simulator, system, *, margin_s: float = FALL_STOP_MARGIN_S,
                 check_period_s: float | None = None) -> FallStop:
    """Makes ``simulator`` stop ``margin_s`` after ``system`` falls; returns the monitor.

    ``system`` is the part of the simulator's diagram that says whether the robot fell:
    a :class:`~drake_handmpc.stations.lipm_plant.LipmPlant` (its ``fallen`` output, 1.0
    once its latched criterion held) or a humanoid station diagram, or its
    ``FallMonitor``, with a ``fall_signals`` output (pelvis height in m, forbidden-contact
    flag; judged by :func:`fall_reason`). The monitor replaces any the simulator had.
    After ``simulator.AdvanceTo(t)`` returns, ``monitor.stopped`` says whether the fall
    ended the run and ``monitor.fall_time_s`` when it fell (s; None without a fall).

    Args:
        simulator: a ``pydrake.systems.analysis.Simulator`` of the diagram holding
            ``system`` (or of ``system`` itself).
        system: the plant or station, as added to the diagram.
        margin_s: how long the run goes on past the fall, s (>= 0).
        check_period_s: judge the fall once per this period, s (None: after every step).
    Raises:
        ConfigError: ``system`` has neither output, or ``margin_s`` is negative.
    """
    from drake_handmpc.core.errors import ConfigError

    margin = float(margin_s)
    if not math.isfinite(margin) or margin < 0.0:
        raise ConfigError(f"margin_s={margin_s!r} must be finite and >= 0")
    context = system.GetMyContextFromRoot(simulator.get_context())
    if system.HasOutputPort("fallen"):
        port = system.GetOutputPort("fallen")

        def fallen(_root) -> bool:
            return bool(port.Eval(context)[0] > 0.5)

        latched = True
    elif system.HasOutputPort("fall_signals"):
        port = system.GetOutputPort("fall_signals")

        def fallen(_root) -> bool:
            return fall_reason(*port.Eval(context)) is not None

        latched = False
    else:
        raise ConfigError(f"system {system.get_name()!r} has no 'fallen' or 'fall_signals' "
                          "output port: pass the LipmPlant or the humanoid station")
    monitor = FallStop(fallen, system, margin_s=margin, check_period_s=check_period_s,
                       latched=latched)
    simulator.set_monitor(monitor)
    return monitor
