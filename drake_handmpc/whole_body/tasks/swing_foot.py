"""Swing-foot task: the swing sole along a smooth trajectory to the next footstep
(6 rows: angular then translational, like Drake's spatial velocity)."""

import dataclasses
import typing

import numpy as np

from drake_handmpc.core.checks import nonnegative, positive
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.whole_body.tasks.base import (
    GainTask,
    TaskConfig,
    orientation3,
    pd3,
    yaw_rotation,
)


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


class SwingFootTask(GainTask):
    """Angular ``[0, 0, ddyaw] + kp e(Rz(yaw), R_WS) + kd ([0, 0, dyaw] - w_WS)`` and
    translational ``a + kp (p - p_WS) + kd (v - v_WS)`` along the swing trajectory.

    Active in single support; the sole is the phase's swing foot, leaving from where it
    was when it left stance (``TickReferences.swing_start_*``).
    """

    num_rows = 6

    def __init__(self, name, config: "SwingFootTaskConfig", model):
        super().__init__(name, config)
        self.apex_height_m = config.apex_height_m
        self._sole_frames = model.frames.sole_frames

    def active(self, refs):
        return refs.phase.swing_foot is not None

    def trajectory(self, refs) -> SwingTrajectory:
        """This tick's swing trajectory (single support only)."""
        phase = refs.phase
        return SwingTrajectory(
            p_start=refs.swing_start_position,
            p_end=np.array([phase.touchdown_xy[0], phase.touchdown_xy[1], 0.0]),
            yaw_start=refs.swing_start_yaw, yaw_end=phase.touchdown_yaw,
            t_start=phase.liftoff_time_s, t_end=phase.touchdown_time_s,
            apex_height=self.apex_height_m,
        )

    def fill(self, kin, refs, rows, start):
        stop = start + 6
        foot = refs.phase.swing_foot
        p, v, a, yaw, dyaw, ddyaw = self.trajectory(refs).evaluate_floats(refs.t)
        V = kin.V_WS[foot].tolist()
        kp, kd = self.kp, self.kd
        angular = orientation3(kin.R_WS[foot], V[:3], yaw_rotation(yaw), kp, kd)
        angular[2] += ddyaw + kd * dyaw
        rows.J[start:stop] = kin.J_feet[foot]
        rows.jdv[start:stop] = kin.Jdv_feet[foot]
        rows.a_des[start:stop] = angular + pd3(a, p, kin.p_WS[foot].tolist(), v, V[3:],
                                               kp, kd)

    def measure(self, plant, plant_context, refs):
        X = self._sole_frames[refs.phase.swing_foot].CalcPoseInWorld(plant_context)
        return X.rotation().matrix(), X.translation()


@dataclasses.dataclass
class SwingFootTaskConfig(TaskConfig):
    """Weight, stiffness (1/s^2), damping (1/s) and apex height of the swing task."""

    task: typing.ClassVar[type] = SwingFootTask

    weight: float = positive(100.0)
    kp: float = nonnegative(400.0)
    kd: float = nonnegative(40.0)
    # Apex height of the swing trajectory above the straight line liftoff->touchdown, m.
    apex_height_m: float = nonnegative(0.06)
