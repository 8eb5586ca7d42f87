"""The task seam of the whole-body QP: ``Task``, ``TaskConfig`` and the row ``TaskStack``.

A task is a named, weighted set of rows ``J vdot + Jdot_v ~= a_des`` (world frame).
Its configuration group (a ``TaskConfig`` dataclass, one field of
``WholeBodyControllerConfig``) builds it once, when the controller is constructed;
the controller keeps the tasks in one ordered ``TaskStack`` and each tick calls
``TaskStack.fill``, a loop over the tasks. Adding a task is one file (its config
group and its ``Task``) plus one field in the controller's configuration.

Fixed tasks (``Task.fixed``: J and weight never change, e.g. the posture task's
selection rows) come first in the stack; their Gram matrix ``J' W J`` is computed
once and the QP reuses it, so a tick only refreshes their targets.
"""

from __future__ import annotations

import dataclasses
import math
import operator
import typing

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.whole_body.support import DOUBLE_SUPPORT, SupportPhase


@dataclasses.dataclass(frozen=True)
class TaskModel:
    """What a task may read when it is built (once, at controller construction).

    Attributes:
        plant: the finalized MultibodyPlant the controller drives.
        frames: its ``kinematics.RobotFrames``.
        q_nominal: (nq,) the nominal positions, rad / m.
        actuated_q_index, actuated_v_index: each actuator's joint position / velocity
            index, in actuator order (a slice when contiguous).
        actuated_selection: (na, nv) rows selecting each actuator's velocity (B^T).
    """

    plant: object
    frames: object
    q_nominal: np.ndarray
    actuated_q_index: object
    actuated_v_index: object
    actuated_selection: np.ndarray


@dataclasses.dataclass
class TickReferences:
    """What a task may read each tick besides the ``TickKinematics``.

    One object per controller context, overwritten every tick (no allocation).

    Attributes:
        t: the tick's time, s.
        plant_context: the controller's plant context, set to this tick's state (a
            task that needs more than ``TickKinematics`` may query the plant with it).
        com_desired: (9,) CoM position (m), velocity (m/s), acceleration (m/s^2).
        phase: the ``SupportPhase`` of this tick.
        swing_start_position, swing_start_yaw: the swing sole's pose when it left
            stance (m, rad); meaningful in single support only.
        hand_tracking: the palm position task is on (reaching, releasing, or in
            contact with the hand force outside the QP).
        hand_in_contact: the hand is in contact.
        hand_target: (3,) palm target, m, world.
        hand_normal: (3,) the chosen candidate's outward unit normal, world (zero while
            the hand is idle or the command has no candidate).
        R_heading: (3, 3) the heading frame (mean yaw of the soles), the pelvis' and
            torso's orientation target.
    """

    t: float = 0.0
    plant_context: object = None
    com_desired: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(9))
    phase: SupportPhase = DOUBLE_SUPPORT
    swing_start_position: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    swing_start_yaw: float = 0.0
    hand_tracking: bool = False
    hand_in_contact: bool = False
    hand_target: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    hand_normal: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    R_heading: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))


class Task:
    """One weighted block of rows of the QP cost ``w ||J vdot + Jdot_v - a_des||^2``.

    Attributes:
        name: the configuration field it was built from (e.g. ``"com"``).
        num_rows: rows it writes when active.
        weight: its weight, dimensionless (1/s^4 after the task's units).
        fixed: J and weight never change; ``constant_jacobian`` gives J once and
            ``fill`` writes only Jdot v and a_des (the fixed-Gram fast path).
    """

    name: str = ""
    num_rows: int = 0
    weight: float = 0.0
    fixed: bool = False

    def __deepcopy__(self, memo):
        # Built once and never changed: copies of a controller context share the tasks.
        return self

    def constant_jacobian(self) -> np.ndarray:
        """(num_rows, nv) J of a fixed task."""
        raise NotImplementedError(f"task {self.name!r} is not fixed")

    def active(self, refs: TickReferences) -> bool:
        """Whether the task has rows this tick (fixed tasks are always active)."""
        return True

    def fill(self, kin, refs: TickReferences, rows: TaskStack, start: int) -> None:
        """Writes rows ``start .. start + num_rows`` of ``rows.J`` (unless fixed),
        ``rows.jdv`` (Jdot v) and ``rows.a_des`` (desired accelerations)."""
        raise NotImplementedError

    def measure(self, plant, plant_context, refs: TickReferences):
        """What the rows differentiate, for finite-difference checks: ``(R, p)`` with
        R a (3, 3) world rotation whose angular velocity the first three rows are (or
        None) and p the (k,) vector the remaining rows are the rate of (or None)."""
        raise NotImplementedError


class GainTask(Task):
    """A task whose group gives its weight and the gains of its PD law: ``kp`` (1/s^2)
    and ``kd`` (1/s)."""

    def __init__(self, name: str, config):
        self.name = name
        self.weight = config.weight
        self.kp, self.kd = config.kp, config.kd


class FrameOrientationTask(GainTask):
    """``a_des = kp e(R_heading, R) - kd w`` of one body frame, rad/s^2, world (3 angular
    rows): the pelvis and torso tasks.

    ``body`` names the frame's fields of ``TickKinematics``: ``J_<body>``,
    ``Jdv_<body>`` and ``R_W<letter>``, ``w_W<letter>``. With a ``jacobian`` (a constant
    selection, (3, nv)) the task is fixed and its J is not rewritten each tick.
    """

    num_rows = 3

    def __init__(self, name: str, config, frame, body: str, letter: str,
                 jacobian: np.ndarray | None = None):
        super().__init__(name, config)
        self._frame = frame
        self._rows_of = operator.attrgetter(f"J_{body}", f"Jdv_{body}", f"R_W{letter}",
                                            f"w_W{letter}")
        self._jacobian = jacobian
        self.fixed = jacobian is not None

    def constant_jacobian(self):
        if self._jacobian is None:
            return super().constant_jacobian()
        return self._jacobian

    def fill(self, kin, refs, rows, start):
        stop = start + 3
        J, Jdv, R, w = self._rows_of(kin)
        if not self.fixed:
            rows.J[start:stop] = J
        rows.jdv[start:stop] = Jdv  # zero for a constant selection
        rows.a_des[start:stop] = orientation3(R, w.tolist(), refs.R_heading, self.kp, self.kd)

    def measure(self, plant, plant_context, refs):
        return self._frame.CalcRotationMatrixInWorld(plant_context).matrix(), None


class TaskConfig:
    """Base of a task's configuration group (a dataclass of checked fields); ``task``,
    a class attribute, is the ``Task`` class it builds as ``task(name, group, model)``."""

    task: typing.ClassVar[type]

    def build(self, name: str, model: TaskModel) -> Task:
        """The task, built once for the controller (``name``: its config field)."""
        return self.task(name, self, model)


@dataclasses.dataclass
class TaskStack:
    """Stacked task rows: ``J[:rows] vdot ~= r[:rows]`` (r = a_des - Jdot v), weights w.

    The first ``fixed_rows`` rows may be fixed (``fix``): their J and w never change,
    so the QP reuses their Gram matrix ``fixed_gram = J' W J``. ``for_tasks`` lays out
    an ordered task list (row offsets from the tasks' ``num_rows``) and ``fill`` runs a
    tick; ``add`` appends raw rows (tools and tests).
    """

    J: np.ndarray
    r: np.ndarray
    w: np.ndarray
    jdv: np.ndarray
    a_des: np.ndarray
    rows: int = 0
    fixed_rows: int = 0
    fixed_gram: np.ndarray | None = None
    tasks: tuple = ()
    # Row where each task of ``tasks`` starts this tick, -1 if inactive.
    starts: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=int))
    _fixed: tuple = ()
    _varying: tuple = ()

    @staticmethod
    def allocate(max_rows: int, nv: int) -> TaskStack:
        return TaskStack(J=np.zeros((max_rows, nv)), r=np.zeros(max_rows),
                         w=np.zeros(max_rows), jdv=np.zeros(max_rows),
                         a_des=np.zeros(max_rows))

    @staticmethod
    def for_tasks(tasks, nv: int, fixed_gram: bool = True) -> TaskStack:
        """A stack for ``tasks`` (in order; fixed ones first): rows for all of them,
        the fixed tasks' J and weights written and their Gram cached. With
        ``fixed_gram=False`` every task is treated as varying (the plain path)."""
        tasks = tuple(tasks)
        names = [task.name for task in tasks]
        if len(set(names)) != len(names):
            raise ConfigError(f"task names {names} must be unique")
        is_fixed = [fixed_gram and task.fixed for task in tasks]
        if any(is_fixed[i + 1] and not is_fixed[i] for i in range(len(tasks) - 1)):
            raise ConfigError(f"fixed tasks must come first in the stack: {names}")
        stack = TaskStack.allocate(sum(task.num_rows for task in tasks), nv)
        stack.tasks = tasks
        stack.starts = np.full(len(tasks), -1, dtype=int)
        fixed = []
        for index, task in enumerate(tasks):
            if not is_fixed[index]:
                continue
            start, stop = stack.rows, stack.rows + task.num_rows
            stack.J[start:stop] = task.constant_jacobian()
            stack.w[start:stop] = task.weight
            stack.starts[index] = start
            stack.rows = stop
            fixed.append((task, start))
        stack.fix()
        stack._fixed = tuple(fixed)
        # A fixed task on the plain path: its constant J is copied in every tick.
        stack._varying = tuple(
            (index, task, task.constant_jacobian() if task.fixed else None)
            for index, task in enumerate(tasks) if not is_fixed[index])
        return stack

    def clear(self) -> None:
        """Drops every row after the fixed ones."""
        self.rows = self.fixed_rows

    def add(self, J: np.ndarray, Jdv, a_des, weight: float) -> None:
        """Appends rows ``J vdot + Jdv ~= a_des`` with a scalar weight."""
        k = J.shape[0]
        start, stop = self.rows, self.rows + k
        if stop > self.J.shape[0]:
            raise ConfigError(f"TaskStack holds {self.J.shape[0]} rows, asked for {stop}")
        self.J[start:stop] = J
        self.jdv[start:stop] = Jdv
        self.a_des[start:stop] = a_des
        np.subtract(self.a_des[start:stop], self.jdv[start:stop], out=self.r[start:stop])
        self.w[start:stop] = weight
        self.rows = stop

    def append(self, task: Task, kin, refs: TickReferences) -> int:
        """Appends one (varying) task's rows now; returns its first row."""
        start, stop = self.rows, self.rows + task.num_rows
        if stop > self.J.shape[0]:
            raise ConfigError(f"TaskStack holds {self.J.shape[0]} rows, asked for {stop}")
        task.fill(kin, refs, self, start)
        if task.fixed:
            self.J[start:stop] = task.constant_jacobian()
        self.w[start:stop] = task.weight
        np.subtract(self.a_des[start:stop], self.jdv[start:stop], out=self.r[start:stop])
        self.rows = stop
        return start

    def fix(self) -> None:
        """Declares the rows added so far fixed: J and w constant from now on."""
        k = self.rows
        J = self.J[:k]
        self.fixed_rows = k
        self.fixed_gram = J.T @ (J * self.w[:k, None])

    def fill(self, kin, refs: TickReferences) -> None:
        """One tick: every task of ``for_tasks`` writes its rows (inactive ones none),
        then ``r = a_des - Jdot v``."""
        for task, start in self._fixed:
            task.fill(kin, refs, self, start)
        row = self.fixed_rows
        starts = self.starts
        w = self.w
        for index, task, constant_J in self._varying:
            if task.active(refs):
                task.fill(kin, refs, self, row)
                stop = row + task.num_rows
                if constant_J is not None:
                    self.J[row:stop] = constant_J
                w[row:stop] = task.weight
                starts[index] = row
                row = stop
            else:
                starts[index] = -1
        self.rows = row
        np.subtract(self.a_des[:row], self.jdv[:row], out=self.r[:row])

    def row_range(self, name: str):
        """``slice`` of the named task's rows this tick, or None if it is inactive."""
        for index, task in enumerate(self.tasks):
            if task.name == name:
                start = int(self.starts[index])
                return None if start < 0 else slice(start, start + task.num_rows)
        raise ConfigError(f"no task named {name!r} in {[t.name for t in self.tasks]}")


# ------------------------------------------------------------------ shared helpers


def rotation_error(R_ref: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-frame rotation vector (axis times angle, rad) taking R to R_ref.

    ``R_ref = exp(skew(e)) R``; robust near 0 and accurate up to angles just below pi.
    """
    return np.array(rotation_error3(R_ref, R))


def rotation_error3(R_ref: np.ndarray, R: np.ndarray) -> tuple:
    """``rotation_error`` as three floats (the 1 kHz path: no small-array numpy ops)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = (R_ref @ R.T).tolist()
    cos_angle = min(1.0, max(-1.0, 0.5 * (r00 + r11 + r22 - 1.0)))
    angle = math.acos(cos_angle)
    sin_angle = math.sin(angle)
    # angle ~ 0: e ~ vee(R_err - R_err^T) / 2; otherwise scaled to the angle.
    scale = 0.5 if sin_angle < 1e-9 else 0.5 * (angle / sin_angle)
    return (r21 - r12) * scale, (r02 - r20) * scale, (r10 - r01) * scale


def yaw_rotation(yaw: float) -> np.ndarray:
    """Rotation about world z by ``yaw`` rad."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_of(R: np.ndarray) -> float:
    """Heading (rad) of a rotation matrix's x axis projected on the ground."""
    return math.atan2(R[1, 0], R[0, 0])


def pd_acceleration(a_ref, x_ref, x, v_ref, v, kp: float, kd: float) -> np.ndarray:
    """``a_ref + kp (x_ref - x) + kd (v_ref - v)``."""
    return a_ref + kp * (x_ref - x) + kd * (v_ref - v)


# The per-tick tasks work on 3-vectors as Python floats: in the closed loop each
# small-array numpy operation costs microseconds (measured: a 3-vector PD law 7.5 us as
# numpy ops, 3.3 us as floats, on the first call after a plant step).


def pd3(a_ref, x_ref, x, v_ref, v, kp: float, kd: float) -> list:
    """``a_ref + kp (x_ref - x) + kd (v_ref - v)`` for 3-sequences, as floats."""
    return [a + kp * (xr - xi) + kd * (vr - vi)
            for a, xr, xi, vr, vi in zip(a_ref, x_ref, x, v_ref, v, strict=True)]


def orientation3(R, w, R_ref, kp: float, kd: float) -> list:
    """``kp e(R_ref, R) - kd w`` as three floats (w a 3-sequence), rad/s^2."""
    return [kp * e - kd * wi for e, wi in zip(rotation_error3(R_ref, R), w, strict=True)]


def orientation_acceleration(R, w, R_ref, kp, kd, w_ref=None, dw_ref=None) -> np.ndarray:
    """``dw_ref + kp e(R_ref, R) + kd (w_ref - w)`` (3,), rad/s^2, world frame."""
    a_des = np.array(orientation3(R, w.tolist(), R_ref, kp, kd))
    if w_ref is not None:
        a_des += kd * w_ref
    if dw_ref is not None:
        a_des += dw_ref
    return a_des
