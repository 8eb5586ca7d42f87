"""The log of one run on either plant: :class:`SimulationLog`, numpy arrays by name, with
its ``log.npz`` file (:meth:`SimulationLog.save_npz`, :meth:`SimulationLog.load_npz`).

:func:`drake_handmpc.running.simulation.simulate` fills it from the loggers of the
station's table; summaries, metrics and figures read it.
"""

# No `from __future__ import annotations`: SimulationLog.load_npz reads the field types.
import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

NO_FALL = float("nan")
"""``SimulationLog.fall_time_s`` of a run without a fall (an npz holds no None)."""

PLAN_FIELDS = ("plans", "plan_times_s", "plan_slack", "plan_failed", "plan_softened",
               "plan_out_of_reach", "plan_solve_ms")
"""The :class:`SimulationLog` fields with one entry per MPC tick (not per sample)."""
NOT_SAVED = {"npz": False}
"""Field metadata of a :class:`SimulationLog` field that ``log.npz`` does not hold."""


@dataclass
class SimulationLog:
    """What one run recorded on either plant, sampled every ``simulation.log_period_s``
    (T samples). A field the run's plant or task does not have is None (never zeros
    standing in for it), except on the humanoid, whose table rows a task lacks are zeros.

    Both plants: ``times_s`` (T,) s; ``com`` (T, 6) CoM position (m) and velocity (m/s)
    (the reduced model's z: its constant height); ``com_desired`` (T, 9) position,
    velocity, acceleration; ``push_force`` (T, 3) N, world; with a hand planner
    ``hand_mode`` (T,), ``chosen_contact`` (T,) (-1: none), ``hand_force_desired`` and
    ``hand_force_true`` (T, 3) N, world, ON the robot (the planned force and the one the
    contact applied: on the reduced model the kinematic hand's), ``palm_position`` (T, 3) m,
    ``hand_touches`` (T,) the hand's touches so far (humanoid: the wrist sensor's count
    from the true force at every control tick; reduced: rises of the kinematic hand's
    contact flag) and ``hand_slipping`` (T,) 1 where the hand slips (humanoid: a slip speed
    above ``closed_loop.SLIP_SPEED_MPS``; reduced: the hand's force on the face of the
    chosen candidate's friction pyramid, where the kinematic hand cuts it). With a walking
    MPC, per MPC tick (K plans): ``plans``
    (the WalkingPlans, not in ``log.npz``), ``plan_times_s`` (K,), ``plan_slack`` (K, N, 2)
    m, ``plan_failed`` (K,), ``plan_softened`` (K,) (the plan needed the softened retry),
    ``plan_out_of_reach`` (K,) (planned on ``mpc.out_of_reach_polygon_scale``'s polygon),
    ``plan_solve_ms`` (K,).

    Humanoid only: ``q`` (T, nq) and ``v`` (T, nv) plant positions (rad, m) and
    velocities; ``hand_force_measured`` (T, 3) N; ``hand_target`` (T, 3) m;
    ``sole_positions`` (T, 2, 3) m (left, right); ``actuation`` (T, na) N m;
    ``fall_signals`` (T, 2) pelvis height (m) and forbidden-contact code
    (``stations.falls.fall_body_code``: 0 none, bit i ``FALL_BODY_GROUPS[i]``); ``footstep``
    (T, 8) the MPC footstep plan (see ``walking.system.FOOTSTEP_VECTOR_SIZE``; zeros when
    not walking); ``hand_normal`` (3,) the unit normal of the surface the hand was sent to
    (the reach target's, or the first candidate the hand planner chose), NaN when there
    was none; the controller's counts. Reduced only: ``zmp`` (T, 2) m, ``foot_state``
    (T, 6), ``fallen`` (T, 1), and with the hand ``reach_delay_steps`` (T, 1),
    ``hand_contact`` (T, 1), ``slip_count`` (T, 1), ``hand_zmp_shift`` (T, 2) m (the Delta Z
    the applied hand force gives through eq. 7).
    Scalars: wall time, real-time factor, failure counts, the fall verdict.
    """

    scenario_name: str
    task: str
    times_s: np.ndarray
    com: np.ndarray
    com_desired: np.ndarray
    sim_time_s: float
    wall_time_s: float
    fell: bool
    # The fall time in seconds; NO_FALL (NaN) when the robot did not fall (summaries: null).
    fall_time_s: float
    # scenario.plant: "humanoid" or "lipm".
    plant: str = "humanoid"
    real_time_factor: float = float("nan")
    # What stopped the simulator (the exception's type and message); None when nothing did.
    error: str | None = None
    # Why it fell (falls.FALL_REASONS, lipm_plant.FALL_REASONS); None for no fall.
    fall_reason: str | None = None
    push_force: np.ndarray | None = None
    # (T, 3) N, world, ON the robot: the contact's (applied) and the planned hand force.
    hand_force_true: np.ndarray | None = None
    hand_force_desired: np.ndarray | None = None
    # (T,) the hand planner's mode (HandMode); (T, 3) the palm (reduced: hand) point, m.
    hand_mode: np.ndarray | None = None
    palm_position: np.ndarray | None = None
    # (T,) the hand planner's chosen candidate index (-1: none); empty without a planner
    # on the humanoid, None on the reduced model.
    chosen_contact: np.ndarray | None = field(default_factory=lambda: np.zeros(0))
    hand_touches: np.ndarray | None = field(default_factory=lambda: np.zeros(0))
    hand_slipping: np.ndarray | None = None
    # The Stage-1 solves and failures (fallback plans) over the run; None without a
    # walking MPC.
    mpc_failures: int | None = None
    mpc_solves: int | None = None
    plans: list | None = field(default=None, metadata=NOT_SAVED)
    plan_times_s: np.ndarray | None = None
    plan_slack: np.ndarray | None = None
    plan_failed: np.ndarray | None = None
    plan_softened: np.ndarray | None = None
    plan_out_of_reach: np.ndarray | None = None
    plan_solve_ms: np.ndarray | None = None
    # The hand planner's MIQP runs and why its last one chose nothing (None when it chose),
    # its single-candidate force QPs in contact and how many had no force in the cone, and
    # max |S| over the walking plans it read before its first contact, m (the whole run
    # without contact; NaN without a hand planner).
    hand_planner_miqp_solves: int = field(default_factory=int)
    hand_planner_last_reason: str | None = None
    hand_planner_force_solves: int | None = None
    hand_planner_force_infeasible: int | None = None
    hand_planner_force_full_cone: int | None = None
    max_slack_before_contact_m: float = float("nan")
    # Humanoid only.
    q: np.ndarray | None = None
    v: np.ndarray | None = None
    hand_force_measured: np.ndarray | None = None
    hand_target: np.ndarray | None = None
    sole_positions: np.ndarray | None = None
    actuation: np.ndarray | None = None
    fall_signals: np.ndarray | None = None
    footstep: np.ndarray | None = None
    hand_normal: np.ndarray | None = None
    qp_solves: int | None = None
    qp_failures: int | None = None
    gravity_fallbacks: int | None = None
    # The whole-body controller's first failed tick, s (None: none, or no controller).
    qp_first_failure_time_s: float | None = None
    # (T,) largest slip speed of the hand's point contacts, m/s (contact results).
    hand_slip_speed: np.ndarray | None = None
    # (T, 2) the hand contact phase [phase, commanded normal force N] (empty without a
    # hand planner).
    contact_phase: np.ndarray | None = None
    # Controller ticks whose "feedback" hand torque took the actuation past its limits.
    hand_feedback_clipped_ticks: int | None = None
    # Controller ticks with elbow keep-off rows in the QP, and those whose QP failed with
    # them and was solved again without (whole_body.arm_clearance).
    arm_clearance_ticks: int | None = None
    arm_clearance_dropped_ticks: int | None = None
    # (na,) the controller's torque limit of each actuator (actuation's columns), N m.
    torque_limits_nm: np.ndarray | None = None
    # Names of the columns of q (nq,), v (nv,) and actuation (na,), as the plant gives them
    # (the reduced model has none).
    position_names: np.ndarray | None = None
    velocity_names: np.ndarray | None = None
    actuator_names: np.ndarray | None = None
    # Reduced only: (T, 2) the feet's centre of pressure, m; (T, 6) the feet (left xy,
    # right xy, m; on the ground 1/0); (T, 1) the plant's latched fall flag.
    zmp: np.ndarray | None = None
    foot_state: np.ndarray | None = None
    fallen: np.ndarray | None = None
    reach_delay_steps: np.ndarray | None = None
    hand_contact: np.ndarray | None = None
    slip_count: np.ndarray | None = None
    hand_zmp_shift: np.ndarray | None = None

    def until_fall(self) -> "SimulationLog":
        """The log up to the fall time (itself when the robot did not fall): what summaries,
        metrics and figures are computed from. The run goes on ``FALL_STOP_MARGIN_S`` past
        the fall; ``log.npz`` keeps that too. The per-tick ``plan*`` fields are cut by
        their start time."""
        if not self.fell or not np.isfinite(self.fall_time_s):
            return self
        keep = np.asarray(self.times_s) <= self.fall_time_s + 1e-9
        count = len(keep)
        planned = (None if self.plan_times_s is None
                   else np.asarray(self.plan_times_s) <= self.fall_time_s + 1e-9)
        values = {}
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if item.name in PLAN_FIELDS and value is not None:
                value = ([p for p, k in zip(value, planned, strict=True) if k]
                         if isinstance(value, list) else np.asarray(value)[planned])
            elif isinstance(value, np.ndarray) and value.ndim >= 1 and len(value) == count:
                value = value[keep]
            values[item.name] = value
        return SimulationLog(**values)

    def save_npz(self, path) -> Path:
        """Writes every field into one compressed ``.npz`` file; returns its path. A field
        that is None (``fall_reason`` without a fall, ``error`` without one, a signal the
        plant does not have) is left out: absent, never an empty-string sentinel; so is
        ``plans`` (its arrays are the ``plan_*`` fields)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = {item.name: np.asarray(getattr(self, item.name))
                for item in dataclasses.fields(self)
                if getattr(self, item.name) is not None and item.metadata.get("npz", True)}
        # The planner's port says "no candidate" with -1; the file says it with NaN.
        if "chosen_contact" in data:
            data["chosen_contact"] = index_signal_for_file(data["chosen_contact"])
        # What each array is: the per-sample signals (first axis: times_s) by name.
        count = len(self.times_s)
        data["signal_names"] = np.array(
            [name for name, value in data.items()
             if value.ndim >= 1 and len(value) == count and name != "times_s"
             and name not in PLAN_FIELDS], dtype=str)
        np.savez_compressed(path, **data)
        return path

    @staticmethod
    def load_npz(path) -> "SimulationLog":
        """Reads a file written by :meth:`save_npz`."""
        with np.load(path, allow_pickle=False) as data:
            values = {}
            for item in dataclasses.fields(SimulationLog):
                if item.name not in data and (item.default_factory is not dataclasses.MISSING
                                              or item.default is not dataclasses.MISSING):
                    continue  # absent (None), or written before the field existed: default
                value = data[item.name]
                kind = _scalar_type(item.type)
                if kind is not None:
                    value = kind(value)
                values[item.name] = value
        if values.get("chosen_contact") is not None:
            values["chosen_contact"] = index_signal_from_file(values["chosen_contact"])
        return SimulationLog(**values)


def _scalar_type(annotation):
    """str, float, int or bool for a field annotated so (also ``X | None``), else None."""
    members = typing.get_args(annotation) or (annotation,)
    for kind in (str, float, int, bool):
        if kind in members:
            return kind
    return None


def index_signal_for_file(values) -> np.ndarray:
    """A logged candidate index as ``log.npz`` stores it: float, NaN where no candidate
    was chosen (the planner's ``chosen_contact`` port uses -1 there)."""
    values = np.asarray(values, dtype=float).copy()
    values[values < 0] = np.nan
    return values


def index_signal_from_file(values) -> np.ndarray:
    """The inverse of :func:`index_signal_for_file` (NaN back to the port's -1)."""
    values = np.asarray(values, dtype=float).copy()
    values[~np.isfinite(values)] = -1.0
    return values
