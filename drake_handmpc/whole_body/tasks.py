"""Weighted tasks of the whole-body QP, the swing-foot trajectory and the support phase.

Every task is a set of rows ``J vdot + Jdot_v ~= a_des`` with a weight; the rows are
stacked in one preallocated ``TaskStack`` so the QP cost is built with one product.
All quantities are in the world frame; positions in m, angles in rad, times in s.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_handmpc.errors import ConfigError

LEFT, RIGHT = 0, 1
SIDE_INDEX = {"left": LEFT, "right": RIGHT}


@dataclasses.dataclass
class TaskStack:
    """Stacked task rows: ``J[:rows] vdot ~= r[:rows]`` (r = a_des - Jdot v), weights w.

    The first ``fixed_rows`` rows may be fixed (``fix``): their J and w never change
    (e.g. the posture task's selection rows), so the QP reuses their Gram matrix
    ``fixed_gram = J' W J`` and a tick only refreshes their targets (``set_targets``).
    """

    J: np.ndarray
    r: np.ndarray
    w: np.ndarray
    rows: int = 0
    fixed_rows: int = 0
    fixed_gram: np.ndarray | None = None

    @staticmethod
    def allocate(max_rows: int, nv: int) -> TaskStack:
        return TaskStack(J=np.zeros((max_rows, nv)), r=np.zeros(max_rows), w=np.zeros(max_rows))

    def clear(self) -> None:
        """Drops every row after the fixed ones."""
        self.rows = self.fixed_rows

    def add(self, J: np.ndarray, Jdv: np.ndarray, a_des: np.ndarray, weight: float) -> None:
        """Appends rows ``J vdot + Jdv ~= a_des`` with a scalar weight."""
        k = J.shape[0]
        start, stop = self.rows, self.rows + k
        if stop > self.J.shape[0]:
            raise ConfigError(f"TaskStack holds {self.J.shape[0]} rows, asked for {stop}")
        self.J[start:stop] = J
        self.r[start:stop] = a_des - Jdv
        self.w[start:stop] = weight
        self.rows = stop

    def add_residual(self, J: np.ndarray, residual, weight: float) -> None:
        """Appends rows ``J vdot ~= residual`` (``residual = a_des - Jdot v``, a sequence)."""
        k = J.shape[0]
        start, stop = self.rows, self.rows + k
        if stop > self.J.shape[0]:
            raise ConfigError(f"TaskStack holds {self.J.shape[0]} rows, asked for {stop}")
        self.J[start:stop] = J
        self.r[start:stop] = residual
        self.w[start:stop] = weight
        self.rows = stop

    def fix(self) -> None:
        """Declares the rows added so far fixed: J and w constant from now on."""
        k = self.rows
        J = self.J[:k]
        self.fixed_rows = k
        self.fixed_gram = J.T @ (J * self.w[:k, None])

    def set_targets(self, start: int, residual: np.ndarray) -> None:
        """Refreshes ``r`` of fixed rows ``start ..`` (``a_des - Jdot v``)."""
        stop = start + len(residual)
        if stop > self.fixed_rows:
            raise ConfigError(f"rows {start}..{stop} are not all fixed ({self.fixed_rows})")
        self.r[start:stop] = residual


def rotation_error(R_ref: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-frame rotation vector (axis times angle, rad) taking R to R_ref.

    ``R_ref = exp(skew(e)) R``; robust near 0 and accurate up to angles just below pi.
    """
    return np.array(_rotation_error3(R_ref, R))


def _rotation_error3(R_ref: np.ndarray, R: np.ndarray) -> tuple:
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


@dataclasses.dataclass(frozen=True)
class SwingTrajectory:
    """Swing of one sole from liftoff to touchdown, with a smooth apex.

    The horizontal motion and the yaw follow the quintic ``s = 10 u^3 - 15 u^4 + 6 u^5``
    of the normalized time u in [0, 1]; the height adds ``apex * 64 u^3 (1 - u)^3`` to the
    straight line, so position, velocity and acceleration are continuous, velocity and
    acceleration vanish at both ends, and the apex is reached at u = 1/2.

    Attributes:
        p_start, p_end: (3,) sole positions at liftoff / touchdown, m.
        yaw_start, yaw_end: headings at liftoff / touchdown, rad.
        t_start, t_end: liftoff and touchdown times, s (t_end > t_start).
        apex_height: height added at mid-swing, m.
    """

    p_start: np.ndarray
    p_end: np.ndarray
    yaw_start: float
    yaw_end: float
    t_start: float
    t_end: float
    apex_height: float

    def evaluate(self, t: float):
        """Position (3,), velocity, acceleration, yaw, yaw rate, yaw acceleration at t."""
        p, v, a, yaw, dyaw, ddyaw = self.evaluate_floats(t)
        return np.array(p), np.array(v), np.array(a), yaw, dyaw, ddyaw

    def evaluate_floats(self, t: float):
        """``evaluate`` with the three vectors as lists of floats (the 1 kHz path)."""
        duration = self.t_end - self.t_start
        if not duration > 0.0:
            raise ConfigError(f"swing duration={duration!r} s must be > 0")
        elapsed = t - self.t_start
        u = min(1.0, max(0.0, elapsed / duration))
        w = 1.0 - u
        s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        b = 64.0 * (u * w) ** 3
        if 0.0 < elapsed < duration:
            ds = 30.0 * (u * w) ** 2 / duration
            dds = 60.0 * u * w * (1.0 - 2.0 * u) / duration**2
            db = 192.0 * (u * w) ** 2 * (1.0 - 2.0 * u) / duration
            ddb = 64.0 * (6.0 * u * w**3 - 18.0 * u**2 * w**2 + 6.0 * u**3 * w) / duration**2
        else:
            ds = dds = db = ddb = 0.0
        start = np.asarray(self.p_start, dtype=float).tolist()
        delta = [end - begin for end, begin in zip(
            np.asarray(self.p_end, dtype=float).tolist(), start, strict=True)]
        p = [begin + d * s for begin, d in zip(start, delta, strict=True)]
        v = [d * ds for d in delta]
        a = [d * dds for d in delta]
        apex = self.apex_height
        p[2] += apex * b
        v[2] += apex * db
        a[2] += apex * ddb
        dyaw = self.yaw_end - self.yaw_start
        return p, v, a, self.yaw_start + dyaw * s, dyaw * ds, dyaw * dds


@dataclasses.dataclass(frozen=True)
class SupportPhase:
    """Which soles are in stance now and, in single support, where the swing goes.

    Attributes:
        stance: (left, right) in contact.
        swing_foot: LEFT, RIGHT or None in double support.
        touchdown_xy: (2,) swing target (sole centre), m, or None.
        touchdown_yaw: swing target heading, rad.
        liftoff_time_s, touchdown_time_s: swing interval, s.
    """

    stance: tuple[bool, bool]
    swing_foot: int | None = None
    touchdown_xy: np.ndarray | None = None
    touchdown_yaw: float = 0.0
    liftoff_time_s: float = 0.0
    touchdown_time_s: float = 0.0


DOUBLE_SUPPORT = SupportPhase(stance=(True, True))


def support_phase_from_plan(plan) -> SupportPhase:
    """The support phase from a ``walking_mpc.FootstepPlan`` (or None: double support).

    Single support needs a next footstep and a positive swing duration; anything else is
    treated as double support (the safe choice). Footsteps keep zero yaw (walking_mpc).
    """
    if plan is None or plan.in_double_support or plan.next_footstep is None:
        return DOUBLE_SUPPORT
    swing = SIDE_INDEX.get(plan.swing_side)
    if swing is None:
        return DOUBLE_SUPPORT
    target = np.asarray(plan.next_footstep.position_xy, dtype=float)
    t0, t1 = float(plan.liftoff_time_s), float(plan.touchdown_time_s)
    if target.shape != (2,) or not (
        math.isfinite(target[0]) and math.isfinite(target[1]) and math.isfinite(t0)
        and math.isfinite(t1) and t1 > t0
    ):
        return DOUBLE_SUPPORT
    stance = (swing != LEFT, swing != RIGHT)
    return SupportPhase(
        stance=stance, swing_foot=swing, touchdown_xy=target, touchdown_yaw=0.0,
        liftoff_time_s=t0, touchdown_time_s=t1,
    )


def pd_acceleration(a_ref, x_ref, x, v_ref, v, kp: float, kd: float) -> np.ndarray:
    """``a_ref + kp (x_ref - x) + kd (v_ref - v)``."""
    return a_ref + kp * (x_ref - x) + kd * (v_ref - v)


# The per-tick tasks below work on 3-vectors as Python floats: in the closed loop each
# small-array numpy operation costs microseconds (measured: a 3-vector PD law 7.5 us as
# numpy ops, 3.3 us as floats, on the first call after a plant step).


def _pd3(a_ref, x_ref, x, v_ref, v, kp: float, kd: float) -> list:
    """``a_ref + kp (x_ref - x) + kd (v_ref - v)`` for 3-sequences, as floats."""
    return [a + kp * (xr - xi) + kd * (vr - vi)
            for a, xr, xi, vr, vi in zip(a_ref, x_ref, x, v_ref, v, strict=True)]


def _minus(a, b) -> list:
    """``a - b`` for two sequences, as floats (a target minus its bias Jdot v)."""
    return [ai - bi for ai, bi in zip(a, b, strict=True)]


def _pd3_residual(a_ref, x_ref, x, v_ref, v, kp: float, kd: float, jdv) -> list:
    """``_pd3(...) - jdv``: the residual a task row stores."""
    return _minus(_pd3(a_ref, x_ref, x, v_ref, v, kp, kd), jdv)


def add_com_task(stack: TaskStack, kin, com_desired: np.ndarray, config) -> np.ndarray:
    """CoM tracking of the Stage-1 plan (9: position m, velocity m/s, acceleration m/s^2).

    Returns the commanded CoM acceleration (3,), m/s^2.
    """
    desired = com_desired.tolist()
    a_des = _pd3(desired[6:9], desired[0:3], kin.p_WCcm.tolist(), desired[3:6],
                 kin.v_WCcm.tolist(), config.com_kp, config.com_kd)
    stack.add_residual(kin.J_com, _minus(a_des, kin.Jdv_com.tolist()), config.com_weight)
    return np.array(a_des)


def _orientation3(R, w, R_ref, kp: float, kd: float) -> list:
    """``kp e(R_ref, R) - kd w`` as three floats (w a 3-sequence)."""
    return [kp * e - kd * wi for e, wi in zip(_rotation_error3(R_ref, R), w, strict=True)]


def orientation_acceleration(R, w, R_ref, kp, kd, w_ref=None, dw_ref=None) -> np.ndarray:
    """``dw_ref + kp e(R_ref, R) + kd (w_ref - w)`` (3,), rad/s^2, world frame."""
    a_des = np.array(_orientation3(R, w.tolist(), R_ref, kp, kd))
    if w_ref is not None:
        a_des += kd * w_ref
    if dw_ref is not None:
        a_des += dw_ref
    return a_des


def add_orientation_task(stack: TaskStack, J_w, Jdv_w, R, w, R_ref, kp, kd, weight,
                         w_ref=None, dw_ref=None) -> None:
    """Angular rows: ``dw_ref + kp e(R_ref, R) + kd (w_ref - w)``, world frame."""
    if w_ref is None and dw_ref is None:
        a_des = _orientation3(R, w.tolist(), R_ref, kp, kd)
        stack.add_residual(J_w, _minus(a_des, Jdv_w.tolist()), weight)
        return
    a_des = orientation_acceleration(R, w, R_ref, kp, kd, w_ref, dw_ref)
    stack.add(J_w, Jdv_w, a_des, weight)


def add_swing_task(stack: TaskStack, kin, foot: int, trajectory: SwingTrajectory, t: float,
                   config) -> None:
    """6-row spatial tracking of the swing sole along ``trajectory`` at time t (s)."""
    p, v, a, yaw, dyaw, ddyaw = trajectory.evaluate_floats(t)
    jdv = kin.Jdv_feet[foot].tolist()
    V = kin.V_WS[foot].tolist()
    kp, kd = config.swing_kp, config.swing_kd
    # Angular: [0, 0, ddyaw] + kp e(Rz(yaw), R_WS) + kd ([0, 0, dyaw] - w_WS).
    angular = _orientation3(kin.R_WS[foot], V[:3], yaw_rotation(yaw), kp, kd)
    angular[2] += ddyaw + kd * dyaw
    residual = _minus(angular, jdv[:3])
    residual += _pd3_residual(a, p, kin.p_WS[foot].tolist(), v, V[3:], kp, kd, jdv[3:])
    stack.add_residual(kin.J_feet[foot], residual, config.swing_weight)


_ZEROS3 = (0.0, 0.0, 0.0)


def add_hand_task(stack: TaskStack, kin, p_target: np.ndarray, config,
                  kp: float | None = None) -> None:
    """Palm position toward ``p_target`` (3, m, world) with zero target velocity.

    ``kp`` (1/s^2) overrides ``config.hand_kp`` (e.g. ``hand_contact_kp`` in contact).
    """
    kp = config.hand_kp if kp is None else kp
    residual = _pd3_residual(_ZEROS3, np.asarray(p_target, dtype=float).tolist(),
                             kin.p_WH.tolist(), _ZEROS3, kin.v_WH.tolist(), kp, config.hand_kd,
                             kin.Jdv_hand.tolist())
    stack.add_residual(kin.J_hand, residual, config.hand_weight)


def posture_acceleration(kin, q_index: np.ndarray, v_index: np.ndarray,
                         q_nominal_actuated: np.ndarray, config) -> np.ndarray:
    """(na,) ``kp (q_nominal - q) - kd v`` of the actuated joints, rad/s^2."""
    return (config.posture_kp * (q_nominal_actuated - kin.q[q_index])
            - config.posture_kd * kin.v[v_index])


def add_posture_task(stack: TaskStack, kin, J_posture: np.ndarray, q_index: np.ndarray,
                     v_index: np.ndarray, q_nominal_actuated: np.ndarray, config) -> None:
    """Every actuated joint toward its nominal angle (rad); ``J_posture`` selects them."""
    a_des = posture_acceleration(kin, q_index, v_index, q_nominal_actuated, config)
    stack.add(J_posture, np.zeros(a_des.shape[0]), a_des, config.posture_weight)
