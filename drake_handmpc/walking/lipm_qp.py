"""The QP of the LIPM walking MPC: its structure per gait phase and its vectors per tick.

Variables per solve (``n = 4 N + 2 m``, plus 2 with the terminal capture
constraint, plus 2 more when it is softened)::

    [S_x (N), S_y (N), U_x (N), U_y (N), F_x (m), F_y (m), V_x, V_y, E_x, E_y]

S the ZMP slack, U the CoM jerk, F the footsteps landing inside the horizon, V
the virtual footstep after it, E the softened terminal rows' violation. The
slack has simple bounds; every other row is general: per axis the ZMP rows,
the kinematic rows between successive footsteps, one block per no-step
half-plane, then (capture mode) the rows ``S_k - S_{k+1}`` holding one slack from
N_D on, the CoM keep-out rows per body half-plane (not in the softened retry),
and the terminal rows. The Hessian and the rows depend on the gait
phase only, so :meth:`LipmQp.build_phase` makes them once per phase; per tick
:meth:`LipmQp.vectors` fills the linear cost and the bounds. The problem and its
cost are described in ``walking.lipm_mpc``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_handmpc.core.config import GaitConfig, MpcConfig, RobotConfig
from drake_handmpc.core.lipm import GRAVITY, prediction_matrices
from drake_handmpc.walking.backends import INFINITY as _INFINITY
from drake_handmpc.walking.gait import GaitSchedule, other_side
from drake_handmpc.walking.plan import Footholds


@dataclass(frozen=True)
class PhaseStructure:
    """The parts of the QP fixed by the gait phase r0 = tick mod cycle."""

    # (N,) per sample: -1 = the foot about to lift off, 0 = the current
    # stance foot (both known), l >= 1 = footstep variable l.
    support_index: np.ndarray
    footstep_used: np.ndarray  # (m,) bool, some sample depends on footstep l + 1
    selection: np.ndarray  # (N, m) 1 where sample k uses footstep variable l + 1
    hessian: np.ndarray  # (n, n)
    constraint_matrix: np.ndarray  # (rows, n) general rows (simple bounds excluded)
    # Terminal capture constraint: the reference footstep R (0 = the current
    # stance foot, known; l >= 1 = footstep variable l); -1 when the
    # constraint is off.
    terminal_reference: int = -1
    # The CoM keep-out rows are in this phase (the hard capture-mode QP; the
    # softened retry leaves them out so it stays feasible).
    keeps_body_out: bool = False


class LipmQp:
    """The QP's sizes and row layout for one gait and MPC configuration (immutable).

    Args:
        robot, gait, mpc: validated configuration.
        schedule: the gait clock.
        half_box: (2,) conservative box half length and half width, m.
        half_planes: ((unit normal (2,), offset m), ...) the no-step half-planes.

    Attributes (what :class:`~drake_handmpc.walking.lipm_mpc.WalkingMpc` reads once):
        num_footsteps: m, the footstep variables per axis.
        num_variables: n without the softened terminal rows' violation E.
        prediction: the LIPM prediction matrices over the horizon
            (``lipm.prediction_matrices``).
    """

    def __init__(self, robot: RobotConfig, gait: GaitConfig, mpc: MpcConfig,
                 schedule: GaitSchedule, half_box: np.ndarray, half_planes: tuple,
                 body_half_planes: tuple = (), path_lateral_m: float = 0.0):
        self._gait, self._mpc, self._schedule = gait, mpc, schedule
        self._path_lateral_m = float(path_lateral_m)
        self._body_half_planes = body_half_planes
        self._cycle_ticks = schedule.cycle_ticks
        self._double_ticks = schedule.double_support_ticks
        N = mpc.horizon_steps
        self._N = N
        self._T = mpc.period_s
        self._height = robot.com_height_m
        self._half_box = half_box
        self._half_planes = half_planes
        # m: most footsteps whose single support starts inside the horizon.
        self._m = max(1, -(-(N - self._double_ticks) // self._cycle_ticks))
        self._terminal = mpc.terminal == "capture"
        self._n = 4 * N + 2 * self._m + (2 if self._terminal else 0)
        self._pred = prediction_matrices(self._T, N, self._height)
        omega = np.sqrt(GRAVITY / self._height)
        # xi_N = c_N + v_N / omega as rows acting on x0 (3,) and on U (N,).
        self._capture_state = (self._pred.position_state[-1]
                               + self._pred.velocity_state[-1] / omega)
        self._capture_jerk = (self._pred.position_jerk[-1]
                              + self._pred.velocity_jerk[-1] / omega)
        self.num_footsteps, self.num_variables, self.prediction = self._m, self._n, self._pred

    def side_of_footstep(self, index: int) -> str:
        return self._schedule.side_of_footstep(index)

    def build_phase(self, r0: int, terminal: bool, soft: bool = False) -> PhaseStructure:
        """Structure for a tick ``r0`` ticks after the start of its cycle.

        ``r0`` < 0 is a tick of the initial double support (cycle 0 starts
        ``-r0`` ticks later); samples before the cycle start are bounded by the
        box spanning both feet (support code -2). ``terminal`` adds the virtual
        footstep and the terminal capture rows; ``soft`` adds their violation
        E (2 variables after V, cost ``slack_weight / 2 |E|^2``).
        """
        N, m, C, nd = self._N, self._m, self._cycle_ticks, self._double_ticks
        support = np.zeros(N, dtype=int)
        for k in range(N):
            t = r0 + k + 1  # ticks after the start of the current cycle
            if t < 0:
                support[k] = -2
                continue
            q, r = divmod(t, C)
            support[k] = q if r >= nd else q - 1
        selection = np.zeros((N, m))
        for k in range(N):
            if support[k] >= 1:
                selection[k, support[k] - 1] = 1.0
        used = selection.any(axis=0)
        reference = -1
        if terminal:
            # The footstep landed last by the horizon end (sample N-1 at tick
            # r0 + N): footstep q of that cycle, capped at the last variable.
            end = r0 + N
            reference = min(end // C, m) if end >= 0 else 0
            used = used.copy()
            used[:reference] = True  # they land inside the horizon and bound V
        pred = self._pred
        cfg = self._mpc
        Pzu, Pvu = pred.zmp_jerk, pred.velocity_jerk
        w_reg = cfg.footstep_regularization_weight
        difference = _difference_matrix(m)
        H_uu = (cfg.jerk_weight * np.eye(N) + cfg.velocity_weight * Pvu.T @ Pvu
                + cfg.zmp_weight * Pzu.T @ Pzu)
        H_uf = -cfg.zmp_weight * Pzu.T @ selection
        H_ff = cfg.zmp_weight * selection.T @ selection + w_reg * difference.T @ difference
        H_path = cfg.lateral_path_weight * np.eye(m)  # lateral_path_weight / 2 |F_y - path|^2
        n = 4 * N + 2 * m + (2 if terminal else 0) + (2 if terminal and soft else 0)
        H = np.zeros((n, n))
        H[: 2 * N, : 2 * N] = cfg.slack_weight * np.eye(2 * N)
        for axis in range(2):
            u = slice(2 * N + axis * N, 2 * N + (axis + 1) * N)
            f = slice(4 * N + axis * m, 4 * N + (axis + 1) * m)
            H[u, u] = H_uu
            H[u, f] = H_uf
            H[f, u] = H_uf.T
            H[f, f] = H_ff + (H_path if axis == 1 else 0.0)
            if terminal:
                # _VIRTUAL_FOOTSTEP_WEIGHT / 2 |V - R|^2 (R known: linear term in _vectors).
                v = 4 * N + 2 * m + axis
                H[v, v] += _VIRTUAL_FOOTSTEP_WEIGHT
                if reference >= 1:
                    r = 4 * N + axis * m + reference - 1
                    H[r, r] += _VIRTUAL_FOOTSTEP_WEIGHT
                    H[v, r] -= _VIRTUAL_FOOTSTEP_WEIGHT
                    H[r, v] -= _VIRTUAL_FOOTSTEP_WEIGHT
        H = 0.5 * (H + H.T)
        rows = []
        # ZMP rows per axis: Pzu U - selection F + S in [lo, hi] - Pzs x0 + known.
        for axis in range(2):
            block = np.zeros((N, n))
            block[:, axis * N:(axis + 1) * N] = np.eye(N)
            block[:, 2 * N + axis * N:2 * N + (axis + 1) * N] = Pzu
            block[:, 4 * N + axis * m:4 * N + (axis + 1) * m] = -selection
            rows.append(block)
        # Kinematic rows per axis: F_l - F_{l-1} in limits (F_0 the known stance).
        for axis in range(2):
            block = np.zeros((m, n))
            block[:, 4 * N + axis * m:4 * N + (axis + 1) * m] = difference
            rows.append(block)
        # Half-plane rows: n . F_l >= d.
        for normal, _ in self._half_planes:
            block = np.zeros((m, n))
            block[:, 4 * N:4 * N + m] = normal[0] * np.eye(m)
            block[:, 4 * N + m:4 * N + 2 * m] = normal[1] * np.eye(m)
            rows.append(block)
        if terminal:
            # One hand shift from N_D on: S_k - S_{k+1} = 0 for k >= N_D (bounds per
            # tick; free before N_D, where S is 0 by its bounds).
            for axis in range(2):
                block = np.zeros((N - 1, n))
                block[:, axis * N:axis * N + N - 1] = np.eye(N - 1)
                block[:, axis * N + 1:axis * N + N] -= np.eye(N - 1)
                rows.append(block)
            # CoM keep-out: n . c_k >= d for every sample and body half-plane.
            Ppu = pred.position_jerk
            for normal, _ in (() if soft else self._body_half_planes):
                block = np.zeros((N, n))
                block[:, 2 * N:3 * N] = normal[0] * Ppu
                block[:, 3 * N:4 * N] = normal[1] * Ppu
                rows.append(block)
            terminal_rows = self._terminal_rows(reference, n)
            if soft:
                for axis in range(2):
                    e = 4 * N + 2 * m + 2 + axis
                    terminal_rows[axis][0, e] = 1.0
                    H[e, e] = cfg.slack_weight
            rows.extend(terminal_rows)
        return PhaseStructure(
            support_index=support,
            footstep_used=used,
            selection=selection,
            hessian=H,
            constraint_matrix=np.vstack(rows),
            terminal_reference=reference,
            keeps_body_out=terminal and not soft and bool(self._body_half_planes),
        )

    def _terminal_rows(self, reference: int, n: int) -> list[np.ndarray]:
        """Rows of the terminal capture constraint, in the order :meth:`_vectors` bounds them.

        Per axis ``xi_N + S_N - V`` (bounds: +-half - the x0 part of xi_N); per
        axis ``V - R`` (bounds: kinematic limits, + R when R is known); per
        half-plane ``n . V`` (bound: >= d).
        """
        N, m = self._N, self._m
        rows = []
        for axis in range(2):
            row = np.zeros((1, n))
            row[0, axis * N + N - 1] = 1.0
            row[0, 2 * N + axis * N:2 * N + (axis + 1) * N] = self._capture_jerk
            row[0, 4 * N + 2 * m + axis] = -1.0
            rows.append(row)
        for axis in range(2):
            row = np.zeros((1, n))
            row[0, 4 * N + 2 * m + axis] = 1.0
            if reference >= 1:
                row[0, 4 * N + axis * m + reference - 1] = -1.0
            rows.append(row)
        for normal, _ in self._half_planes:
            row = np.zeros((1, n))
            row[0, 4 * N + 2 * m:4 * N + 2 * m + 2] = normal
            rows.append(row)
        return rows

    def support_regions(self, phase: PhaseStructure, q0: int, footholds: Footholds,
                        half_box: np.ndarray | None = None):
        """Per sample: (N, 2) lower and upper corners of the known support box
        (relative to zero for samples bounded by a footstep variable), and the
        (N, 2) known centre the ZMP tracks (zero for variable samples); ``half_box``
        (2,) m replaces the conservative box's half sizes (None: keep them)."""
        stance_side = self.side_of_footstep(q0)
        stance = footholds.of(stance_side)
        lifting = footholds.of(other_side(stance_side))
        code = phase.support_index[:, None]
        both_lo = np.minimum(stance, lifting)
        both_hi = np.maximum(stance, lifting)
        center = np.where(code == 0, stance,
                          np.where(code == -1, lifting,
                                   np.where(code == -2, 0.5 * (stance + lifting), 0.0)))
        half = self._half_box if half_box is None else half_box
        lower = np.where(code == -2, both_lo - half, center - half)
        upper = np.where(code == -2, both_hi + half, center + half)
        return lower, upper, center

    def vectors(self, phase: PhaseStructure, q0: int, x0: np.ndarray,
                 footholds: Footholds, delay: int, velocity: np.ndarray,
                 half_box: np.ndarray | None = None):
        N, m = self._N, self._m
        cfg, pred, gait = self._mpc, self._pred, self._gait
        stance = footholds.of(self.side_of_footstep(q0))
        half_box = self._half_box if half_box is None else half_box
        region_lo, region_hi, center = self.support_regions(phase, q0, footholds, half_box)
        cycle_time = self._cycle_ticks * self._T
        linear = np.zeros(phase.hessian.shape[0])
        lower_rows, upper_rows = [], []
        difference = _difference_matrix(m)
        sides = [self.side_of_footstep(q0 + l) for l in range(1, m + 1)]
        width_sign = np.array([1.0 if side == "left" else -1.0 for side in sides])
        for axis in range(2):
            state = x0[:, axis]
            zmp_state = pred.zmp_state @ state
            zmp_free = zmp_state - center[:, axis]
            velocity_free = pred.velocity_state @ state - velocity[axis]
            u = slice(2 * N + axis * N, 2 * N + (axis + 1) * N)
            f = slice(4 * N + axis * m, 4 * N + (axis + 1) * m)
            linear[u] = (cfg.velocity_weight * pred.velocity_jerk.T @ velocity_free
                         + cfg.zmp_weight * pred.zmp_jerk.T @ zmp_free)
            nominal = velocity[axis] * cycle_time + (
                0.0 if axis == 0 else width_sign * gait.nominal_step_width_m)
            nominal = np.broadcast_to(nominal, (m,))
            nominal = nominal.copy()
            nominal[0] += stance[axis]
            linear[f] = (-cfg.zmp_weight * phase.selection.T @ zmp_free
                         - cfg.footstep_regularization_weight * difference.T @ nominal)
            if axis == 1 and cfg.lateral_path_weight > 0.0:
                touchdown = np.array([self._schedule.footstep_times(q0 + l)[1]
                                      for l in range(1, m + 1)])
                path = (self._path_lateral_m + velocity[1] * touchdown
                        + 0.5 * width_sign * gait.nominal_step_width_m)
                linear[f] -= cfg.lateral_path_weight * path
            lower_rows.append(region_lo[:, axis] - zmp_state)
            upper_rows.append(region_hi[:, axis] - zmp_state)
        for axis in range(2):
            if axis == 0:
                lo = np.full(m, -gait.max_step_length_m)
                hi = np.full(m, gait.max_step_length_m)
            else:
                lo = np.where(width_sign > 0, gait.min_step_width_m, -gait.max_step_width_m)
                hi = np.where(width_sign > 0, gait.max_step_width_m, -gait.min_step_width_m)
            lo = lo.copy()
            hi = hi.copy()
            lo[0] += stance[axis]
            hi[0] += stance[axis]
            lower_rows.append(lo)
            upper_rows.append(hi)
        for _, offset in self._half_planes:
            lower_rows.append(np.full(m, offset))
            upper_rows.append(np.full(m, _INFINITY))
        if phase.terminal_reference >= 0:
            for _ in range(2):
                # N_D = 0 (the hand is on the surface): per-sample slack, so the
                # plan can let the shift decay and release; a held shift would make
                # the lean c = V - S the plan's equilibrium.
                free = (np.arange(N - 1) < delay) | (delay == 0)
                lower_rows.append(np.where(free, -_INFINITY, 0.0))
                upper_rows.append(np.where(free, _INFINITY, 0.0))
            for normal, offset in (self._body_half_planes if phase.keeps_body_out else ()):
                com_free = (normal[0] * (pred.position_state @ x0[:, 0])
                            + normal[1] * (pred.position_state @ x0[:, 1]))
                lower_rows.append(offset + cfg.body_keep_out_margin_m - com_free)
                upper_rows.append(np.full(N, _INFINITY))
            self._terminal_vectors(phase, q0, x0, stance, linear, lower_rows, upper_rows,
                                   half_box)
        slack_bound = np.full(N, cfg.max_slack_m)
        slack_bound[:delay] = 0.0
        lower = np.concatenate([-slack_bound, -slack_bound, *lower_rows])
        upper = np.concatenate([slack_bound, slack_bound, *upper_rows])
        return linear, lower, upper

    def _terminal_vectors(self, phase: PhaseStructure, q0: int, x0: np.ndarray,
                          stance: np.ndarray, linear, lower_rows, upper_rows,
                          half_box: np.ndarray) -> None:
        """Appends the bounds of :meth:`_terminal_rows`; adds V's linear cost if R is known."""
        gait, reference = self._gait, phase.terminal_reference
        for axis in range(2):
            xi_free = float(self._capture_state @ x0[:, axis])
            lower_rows.append(np.array([-half_box[axis] - xi_free]))
            upper_rows.append(np.array([half_box[axis] - xi_free]))
        virtual_side = self.side_of_footstep(q0 + reference + 1)
        sign = 1.0 if virtual_side == "left" else -1.0
        known = stance if reference == 0 else np.zeros(2)
        limits = ((-gait.max_step_length_m, gait.max_step_length_m),
                  (0.0, gait.max_step_width_m) if sign > 0 else (-gait.max_step_width_m, 0.0))
        for axis in range(2):
            lower_rows.append(np.array([limits[axis][0] + known[axis]]))
            upper_rows.append(np.array([limits[axis][1] + known[axis]]))
        for _, offset in self._half_planes:
            lower_rows.append(np.array([offset]))
            upper_rows.append(np.array([_INFINITY]))
        if reference == 0:
            v = 4 * self._N + 2 * self._m
            linear[v:v + 2] -= _VIRTUAL_FOOTSTEP_WEIGHT * stance

    def violation(self, phase: PhaseStructure, solution, lower, upper) -> float:
        values = np.concatenate([solution[: 2 * self._N], phase.constraint_matrix @ solution])
        return float(max(np.max(lower - values), np.max(values - upper), 0.0))


_VIRTUAL_FOOTSTEP_WEIGHT = 0.1
"""Cost weight (per m^2) pulling the virtual footstep V to its reference footstep.

Only there to keep the QP strictly convex (V appears in constraints only); small
against the footstep regularization (100) so it barely moves the plan (its
multiplier on the terminal rows is at most 0.1 * 0.4 m). 1e-2 left V so weakly
determined that OSQP at eps 1e-5 stopped 7 mm away from daqp's V."""


def _difference_matrix(m: int) -> np.ndarray:
    """(m, m) rows F_l - F_{l-1} with F_0 (the known stance foot) left out."""
    return np.eye(m) - np.eye(m, k=-1)
