"""The whole-body inverse-dynamics QP: assembly in preallocated buffers and a daqp solve.

Pure numpy + daqp, no Drake systems. Decision variables (the full layout)
``x = [vdot (nv), lambda (2 feet x 4 corners x 4 edges), f_hand (3)]``:

- ``vdot``: generalized accelerations, in m/s^2 and rad/s^2.
- ``lambda >= 0``: coefficients on the edges ``(+-mu, +-mu, 1)`` (sole frame) of the
  linearized friction pyramid at each sole corner, in newtons. The corner force is
  ``f = R_WS E lambda_corner``; its normal component is ``sum(lambda_corner)`` and the
  cone is exactly ``|f_x| <= mu f_z, |f_y| <= mu f_z`` in the sole frame.
- ``f_hand``: the force ON the robot at the palm, world frame, in newtons (DESIGN sign
  convention). Fixed to 0 unless the hand force lives in the QP ("in_qp" mode); a
  hand force the caller takes as known enters the equations of motion beside the bias
  instead (``assemble``'s ``known_hand_force``).

Constraints: the 6 floating-base rows of ``M vdot + bias = B u + sum J_S^T w_S +
J_H^T f_hand`` (equalities), one 6-row spatial acceleration constraint per stance sole,
torque limits on the actuated rows (torques recovered from them), in "in_qp" contact
the hand friction pyramid plus a 3-row zero-hand-acceleration constraint, and up to
``max_clearance_rows`` one-sided rows ``c^T vdot >= b`` the caller fills per tick (the
arms' keep-off rows, :mod:`drake_handmpc.whole_body.clearance`). Tasks enter
the cost as ``sum_i w_i ||J_i vdot + Jdot_v_i - a_des_i||^2``.

The QP daqp sees is compact: a swing foot's lambda and an unused hand force are fixed to
zero, so they are left out (single support: 53 instead of 72 variables, about half the
solve time). One buffer set per (stance, hand) configuration is allocated up front;
``QpSolution`` always reports the full layout, with zeros for what was left out.
"""

from __future__ import annotations

import dataclasses

import daqp
import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import contiguous_index, require_finite_array, require_positive

NUM_FEET = 2
NUM_CORNERS = 4
NUM_EDGES = 4
NUM_LAMBDA_PER_FOOT = NUM_CORNERS * NUM_EDGES
NUM_HAND_CONE_ROWS = 5
DAQP_EQUALITY = 5
DAQP_OPTIMAL = 1

# The pyramid edges in the sole frame, columns (+mu,+mu,1), (+mu,-mu,1), (-mu,+mu,1), (-mu,-mu,1).
_EDGE_SIGNS = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])


def skew(p: np.ndarray) -> np.ndarray:
    """The 3x3 matrix with ``skew(p) @ f == cross(p, f)``."""
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def pyramid_edges(mu: float) -> np.ndarray:
    """(3, 4) edge directions of the friction pyramid in the contact frame (z normal)."""
    mu = require_positive("mu", mu)
    edges = np.ones((3, NUM_EDGES))
    edges[0] = mu * _EDGE_SIGNS[:, 0]
    edges[1] = mu * _EDGE_SIGNS[:, 1]
    return edges


def sole_wrench_map(sole_corners_S: np.ndarray, mu: float) -> np.ndarray:
    """(6, 16) map from the 16 edge coefficients of one foot to its wrench at the sole.

    The wrench ``[torque; force]`` is about the sole origin and expressed in the sole
    frame S; rotate both halves by R_WS for the world frame.
    """
    corners = require_finite_array("sole_corners_S", sole_corners_S, (NUM_CORNERS, 3))
    edges = pyramid_edges(mu)
    G = np.zeros((6, NUM_LAMBDA_PER_FOOT))
    for k in range(NUM_CORNERS):
        columns = slice(NUM_EDGES * k, NUM_EDGES * (k + 1))
        G[3:, columns] = edges
        G[:3, columns] = skew(corners[k]) @ edges
    return G


def corner_forces(lam_foot: np.ndarray, R_WS: np.ndarray, mu: float) -> np.ndarray:
    """(4, 3) world-frame corner forces of one foot from its 16 edge coefficients, in N."""
    edges = pyramid_edges(mu)
    local = (edges @ lam_foot.reshape(NUM_CORNERS, NUM_EDGES).T).T
    return local @ R_WS.T


@dataclasses.dataclass
class QpSolution:
    """One solve's outcome. ``success`` is False when daqp failed or returned non-finite."""

    success: bool
    exitflag: int
    iterations: int
    vdot: np.ndarray
    lam: np.ndarray
    f_hand: np.ndarray
    tau: np.ndarray
    # The QP with clearance rows failed and this is the solution without them.
    clearance_dropped: bool = False


class InverseDynamicsQp:
    """Builds the ID QP once (sizes, constant blocks); per tick fills buffers and solves.

    Args:
        actuation_matrix: (nv, na) ``plant.MakeActuationMatrix()``; maps actuator
            efforts u to generalized forces ``B u``.
        torque_limits: (na,) symmetric bound on each actuator effort, in N m, > 0.
        sole_corners_S: (4, 3) sole corners in the sole frame, in m.
        foot_mu: friction coefficient of the foot pyramids, dimensionless, > 0.
        hand_mu: friction coefficient of the hand pyramid, dimensionless, > 0.
        iteration_limit: daqp's iteration limit.
        max_clearance_rows: room for one-sided rows on vdot (``assemble``'s
            ``clearance``), >= 0.
    """

    def __init__(self, actuation_matrix, torque_limits, sole_corners_S, foot_mu: float,
                 hand_mu: float = 1.0, iteration_limit: int = 1000,
                 max_clearance_rows: int = 0):
        B = require_finite_array("actuation_matrix", actuation_matrix, (None, None))
        nv, na = B.shape
        limits = require_finite_array("torque_limits", torque_limits, (na,))
        if np.any(limits < 0):
            raise ConfigError(f"torque_limits={limits!r} must be >= 0")
        base = np.flatnonzero(~np.any(B != 0.0, axis=1))
        if base.size != nv - na:
            raise ConfigError(
                f"actuation_matrix has {base.size} unactuated rows, expected nv - na = {nv - na}"
            )
        self.nv, self.na = nv, na
        self.foot_mu = require_positive("foot_mu", foot_mu)
        self.hand_mu = require_positive("hand_mu", hand_mu)
        self.iteration_limit = int(iteration_limit)
        self.max_clearance_rows = int(max_clearance_rows)
        if self.max_clearance_rows < 0:
            raise ConfigError(f"max_clearance_rows={max_clearance_rows!r} must be >= 0")
        self._B_T = B.T.copy()
        # SDF actuators make B a selection (one 1 per column, distinct rows): B^T y is
        # then an index, not a product.
        rows_of = np.argmax(B != 0.0, axis=0)
        is_selection = (
            na > 0 and np.all(B[rows_of, np.arange(na)] == 1.0)
            and np.count_nonzero(B) == na and np.unique(rows_of).size == na
        )
        self._actuated_rows = contiguous_index(rows_of) if is_selection else None
        self._base_rows = base
        contiguous = base.size > 0 and np.all(np.diff(base) == 1)
        self._base_index = slice(int(base[0]), int(base[-1]) + 1) if contiguous else base
        self._torque_limits = limits.copy()
        self._G_S = sole_wrench_map(sole_corners_S, foot_mu)
        # (2, 3, 16): torque and force halves, each rotated to world by R_WS in one product.
        self._G_S_halves = self._G_S.reshape(2, 3, NUM_LAMBDA_PER_FOOT).copy()

        nl = NUM_FEET * NUM_LAMBDA_PER_FOOT
        self.num_variables = nv + nl + 3  # the full layout of QpSolution
        self.slice_vdot = slice(0, nv)
        self.slice_lambda = slice(nv, nv + nl)
        self.slice_hand = slice(nv + nl, nv + nl + 3)
        # Rows (compact, per tick): base equations, stance soles (6 each), hand pyramid
        # and hand acceleration (in_qp contact), the clearance rows, then the torque
        # limits last, so a first solve can leave them out (see ``solve``).
        self.num_base_rows = base.size
        self.num_constraints = (base.size + 6 * NUM_FEET + NUM_HAND_CONE_ROWS + 3
                                + self.max_clearance_rows + na)

    @staticmethod
    def _key(stance, hand_in_qp: bool) -> tuple:
        return (bool(stance[0]), bool(stance[1]), bool(hand_in_qp))

    def _transpose_B(self, y: np.ndarray) -> np.ndarray:
        """``B^T y`` for a vector or a matrix y with nv rows."""
        if self._actuated_rows is not None:
            return y[self._actuated_rows].copy()  # a copy even when the index is a slice
        return self._B_T @ y

    def _layout(self, key) -> QpBuffers:
        """Buffers of the compact QP of one (left, right, hand) configuration.

        Everything fixed by the configuration is written here once: the zero pattern of
        H and A (entries the per-tick assembly never touches stay zero), the row senses,
        the infinite simple bounds. ``assemble`` then writes only what changes.
        """
        left, right, hand = key
        nv = self.nv
        columns = [np.arange(nv)]
        lambda_columns = [None, None]
        offset = nv
        for foot, active in enumerate((left, right)):
            if active:
                lambda_columns[foot] = slice(offset, offset + NUM_LAMBDA_PER_FOOT)
                start = self.slice_lambda.start + foot * NUM_LAMBDA_PER_FOOT
                columns.append(np.arange(start, start + NUM_LAMBDA_PER_FOOT))
                offset += NUM_LAMBDA_PER_FOOT
        hand_columns = None
        if hand:
            hand_columns = slice(offset, offset + 3)
            columns.append(np.arange(self.slice_hand.start, self.slice_hand.stop))
            offset += 3
        n = offset
        stance_rows = 6 * (int(left) + int(right))
        equality_end = self.num_base_rows + stance_rows
        cone_start = equality_end
        clearance_start = equality_end + (NUM_HAND_CONE_ROWS + 3 if hand else 0)
        torque_start = clearance_start + self.max_clearance_rows
        m = torque_start + self.na
        sense = np.zeros(n + m, dtype=np.int32)
        sense[n: n + equality_end] = DAQP_EQUALITY
        if hand:
            sense[n + cone_start + NUM_HAND_CONE_ROWS: n + torque_start] = DAQP_EQUALITY
        H = np.zeros((n, n))
        upper = np.full(n + m, np.inf)
        lower = np.full(n + m, -np.inf)
        diagonal = np.arange(n) * (n + 1)
        return QpBuffers(
            H=H, f=np.zeros(n), A=np.zeros((m, n)), upper=upper, lower=lower, sense=sense,
            dynamics=np.zeros((nv, n)), bias=np.zeros(nv), full_index=np.concatenate(columns),
            lambda_columns=tuple(lambda_columns), hand_columns=hand_columns,
            clearance_row_start=clearance_start, torque_row_start=torque_start, num_rows=m,
            vdot_diagonal=diagonal[:nv], force_diagonal=diagonal[nv:],
            hand_diagonal=None if hand_columns is None else diagonal[hand_columns],
        )

    def allocate(self) -> QpWorkspace:
        """Fresh buffers for one controller (keep them in a cache entry or state)."""
        layouts = {
            (left, right, hand): self._layout((left, right, hand))
            for left in (False, True) for right in (False, True) for hand in (False, True)
        }
        return QpWorkspace(layouts=layouts, active=(True, True, False))

    def assemble(self, workspace: QpWorkspace, kin, tasks, stance, hand_in_qp: bool,
                 f_hand_desired, hand_force_weight: float, R_WC_hand,
                 hand_max_normal_force: float, stance_foot_kd: float,
                 hand_contact_kd: float, acceleration_regularization: float,
                 force_regularization: float, min_corner_normal_force: float = 0.0,
                 known_hand_force=None, clearance=None) -> None:
        """Fills the buffers of this tick's configuration and marks them active.

        Args:
            workspace: from ``allocate``; the active configuration's buffers are
                overwritten.
            kin: a ``TickKinematics`` (M, bias, sole Jacobians, palm Jacobian).
            tasks: a ``TaskStack`` (stacked rows J, residual targets r = a_des - Jdot v,
                weights w) already filled for this tick; its fixed rows' Gram matrix is
                reused (``TaskStack.fix``).
            stance: (2,) bools, left/right sole in contact.
            hand_in_qp: the hand force is a decision variable with its friction pyramid
                and the palm is held at zero acceleration.
            f_hand_desired: (3,) desired force ON the robot at the palm, world, in N.
            hand_force_weight: weight of ``||f_hand - f_hand_desired||^2``, per N^2.
            R_WC_hand: (3, 3) contact-surface frame ``[b t n]`` of the hand contact,
                n the surface normal pointing toward the robot.
            hand_max_normal_force: upper bound of the hand normal force, in N.
            stance_foot_kd: stance-sole acceleration target ``-kd V_WS``, in 1/s.
            hand_contact_kd: palm acceleration target ``-kd v_WH`` in contact, in 1/s.
            acceleration_regularization, force_regularization: diagonal Hessian terms.
            min_corner_normal_force: lower bound on each stance corner's normal force, N.
            known_hand_force: (3,) or None: a force ON the robot at the palm, world, N,
                taken as known (not a variable): it enters the equations of motion as
                ``J_H^T f`` beside the bias, so the floating-base rows plan with it and
                the torques ``u`` include ``-B^T J_H^T f``. Not with ``hand_in_qp``.
            clearance: None or ``(C, b, k)``: the first k rows of C (>= k, nv) and b
                give this tick's rows ``C vdot >= b`` (k <= ``max_clearance_rows``);
                the rest of the room is left unbounded.
        """
        key = self._key(stance, hand_in_qp)
        workspace.active = key
        buffers = workspace.layouts[key]
        H, f, A = buffers.H, buffers.f, buffers.A
        upper, lower = buffers.upper, buffers.lower
        # A flat view, made here: buffers live in a Context, whose copies (deepcopy)
        # would turn a stored view into an independent array.
        H_flat = H.reshape(-1)
        n = H.shape[0]
        nv = self.nv
        sh = buffers.hand_columns

        # Cost: tasks on vdot (Gram of the varying rows + the fixed rows' cached Gram),
        # regularisation, hand-force tracking. H's off-diagonal force entries stay zero.
        rows, fixed = tasks.rows, tasks.fixed_rows
        varying = tasks.J[fixed:rows]
        gram = varying.T @ (varying * tasks.w[fixed:rows, None])
        if fixed:
            np.add(gram, tasks.fixed_gram, out=H[:nv, :nv])
        else:
            H[:nv, :nv] = gram
        H_flat[buffers.vdot_diagonal] += acceleration_regularization
        f[:nv] = -(tasks.J[:rows].T @ (tasks.w[:rows] * tasks.r[:rows]))
        # The force block of H, the zero force part of f and the corner lower bounds only
        # change with these parameters: written when they do, not every tick.
        constants = (force_regularization, hand_force_weight, min_corner_normal_force)
        rewrite = buffers.constants != constants
        if rewrite:
            H_flat[buffers.force_diagonal] = force_regularization
            f[nv:] = 0.0
            if sh is not None:
                H_flat[buffers.hand_diagonal] += hand_force_weight
            buffers.constants = constants
        if sh is not None:
            f[sh] = -hand_force_weight * np.asarray(f_hand_desired)

        # Dynamics rows D x = B u - bias, i.e. D = [M, -J_S^T G_W (stance), -J_H^T].
        D = buffers.dynamics
        D[:, :nv] = kin.M
        for i in range(NUM_FEET):
            columns = buffers.lambda_columns[i]
            if columns is None:
                continue
            G_W = (kin.R_WS[i] @ self._G_S_halves).reshape(6, NUM_LAMBDA_PER_FOOT)
            D[:, columns] = -(kin.J_feet[i].T @ G_W)
            if rewrite:
                lower[columns] = min_corner_normal_force / NUM_EDGES
        if sh is not None:
            D[:, sh] = -kin.J_hand.T
        bias = buffers.bias
        bias[:] = kin.bias
        if known_hand_force is not None:
            if hand_in_qp:
                raise ConfigError("known_hand_force and hand_in_qp exclude each other")
            bias -= kin.J_hand.T @ known_hand_force

        # General rows, one block after the other (their order is fixed by the layout):
        # row r's bounds sit at n + r.
        # Floating-base equations of motion: D_base x = -bias_base.
        nb = self.num_base_rows
        A[:nb] = D[self._base_index]
        upper[n: n + nb] = -bias[self._base_index]
        lower[n: n + nb] = upper[n: n + nb]
        row = nb
        # Stance soles: J_S vdot = -Jdot_v_S - kd V_WS (6 rows each; force columns zero).
        for i in range(NUM_FEET):
            if stance[i]:
                A[row: row + 6, :nv] = kin.J_feet[i]
                target = -kin.Jdv_feet[i] - stance_foot_kd * kin.V_WS[i]
                upper[n + row: n + row + 6] = target
                lower[n + row: n + row + 6] = target
                row += 6
        if sh is not None:
            # Hand pyramid: n.f in [0, fmax], |b.f|, |t.f| <= mu n.f.
            R = np.asarray(R_WC_hand)
            b, t, normal = R[:, 0], R[:, 1], R[:, 2]
            mu = self.hand_mu
            block = A[row: row + NUM_HAND_CONE_ROWS]
            block[0, sh] = normal
            block[1, sh] = b - mu * normal
            block[2, sh] = -b - mu * normal
            block[3, sh] = t - mu * normal
            block[4, sh] = -t - mu * normal
            upper[n + row: n + row + NUM_HAND_CONE_ROWS] = 0.0
            upper[n + row] = hand_max_normal_force
            lower[n + row] = 0.0
            row += NUM_HAND_CONE_ROWS
            # The palm in contact does not accelerate: J_H vdot = -Jdot_v_H - kd v_WH.
            A[row: row + 3, :nv] = kin.J_hand
            target = -kin.Jdv_hand - hand_contact_kd * kin.v_WH
            upper[n + row: n + row + 3] = target
            lower[n + row: n + row + 3] = target
            row += 3
        # Clearance rows: C vdot >= b; the unused room is a zero row without bounds.
        room = self.max_clearance_rows
        if room:
            used = 0
            if clearance is not None:
                C, b, used = clearance
                if used > room:
                    raise ConfigError(f"{used} clearance rows exceed the room for {room}")
                A[row: row + used, :nv] = C[:used]
                lower[n + row: n + row + used] = b[:used]
            A[row + used: row + room] = 0.0
            lower[n + row + used: n + row + room] = -np.inf
            upper[n + row: n + row + room] = np.inf
            buffers.clearance_rows_used = used
            row += room
        # Torque limits last: u = B^T (D x + bias) within +- limits. Their matrix rows
        # B^T D are written only when a solve needs them (``_torque_rows``).
        Bb = self._transpose_B(bias)
        buffers.torque_bias = Bb
        upper[n + row: n + row + self.na] = self._torque_limits - Bb
        lower[n + row: n + row + self.na] = -self._torque_limits - Bb
        buffers.torque_rows_written = False

    def _torque_rows(self, buffers: QpBuffers) -> None:
        """Writes the torque-limit rows ``B^T D`` of A (once per assembly)."""
        if not buffers.torque_rows_written:
            start = buffers.torque_row_start
            buffers.A[start: buffers.num_rows] = self._transpose_B(buffers.dynamics)
            buffers.torque_rows_written = True

    def _torque_rows_hold(self, buffers: QpBuffers, BDx: np.ndarray, slack: float) -> bool:
        n = buffers.H.shape[0]
        start, stop = buffers.torque_row_start, buffers.num_rows
        return bool((BDx <= buffers.upper[n + start: n + stop] + slack).all()
                    and (BDx >= buffers.lower[n + start: n + stop] - slack).all())

    def solve(self, workspace: QpWorkspace) -> QpSolution:
        """Solves the active configuration's QP with daqp; checks exit flag and finiteness.

        The torque-limit rows are first left out; if that solution satisfies them it is
        also the optimum of the full QP (adding constraints that hold at the optimum of
        a convex relaxation does not move it), otherwise the full QP is solved. When a
        QP with clearance rows fails, it is solved again without them
        (``QpSolution.clearance_dropped``; the iterations add up).
        """
        buffers = workspace.layouts[workspace.active]
        solution = self._solve(buffers)
        if solution.success or not buffers.clearance_rows_used:
            return solution
        n = buffers.H.shape[0]
        start = n + buffers.clearance_row_start
        buffers.lower[start: start + buffers.clearance_rows_used] = -np.inf
        buffers.clearance_rows_used = 0
        retry = self._solve(buffers)
        retry.iterations += solution.iterations
        retry.clearance_dropped = True
        return retry

    def _solve(self, buffers: QpBuffers) -> QpSolution:
        n = buffers.H.shape[0]
        start, stop = buffers.torque_row_start, buffers.num_rows
        x, exitflag, iterations = self._daqp(buffers, start)
        BDx = None
        ok = exitflag == DAQP_OPTIMAL and x.shape == (n,) and bool(np.isfinite(x).all())
        if ok:
            BDx = self._transpose_B(buffers.dynamics @ x)  # = the torque rows times x
            # 1e-9 N m slack: daqp's primal tolerance on these rows would be ~1e-6.
            if not self._torque_rows_hold(buffers, BDx, 1e-9):
                self._torque_rows(buffers)
                x, exitflag, more = self._daqp(buffers, stop)
                iterations += more
                BDx = None
                ok = (exitflag == DAQP_OPTIMAL and x.shape == (n,)
                      and bool(np.isfinite(x).all()))
        full = np.zeros(self.num_variables)
        if ok:
            if BDx is None:
                BDx = self._transpose_B(buffers.dynamics @ x)
            tau = BDx + buffers.torque_bias
            ok = bool(np.isfinite(tau).all())
        if ok:
            full[buffers.full_index] = x
        else:
            tau = np.zeros(self.na)
        return QpSolution(
            success=ok,
            exitflag=int(exitflag),
            iterations=int(iterations),
            # Views of this solve's own fresh array (nothing else holds it).
            vdot=full[self.slice_vdot],
            lam=full[self.slice_lambda],
            f_hand=full[self.slice_hand],
            tau=tau,
        )

    def _daqp(self, buffers: QpBuffers, num_rows: int):
        n = buffers.H.shape[0]
        x, _, exitflag, info = daqp.solve(
            buffers.H, buffers.f, buffers.A[:num_rows], buffers.upper[: n + num_rows],
            buffers.lower[: n + num_rows], buffers.sense[: n + num_rows],
            iter_limit=self.iteration_limit,
        )
        iterations = int(info.get("iterations", 0)) if isinstance(info, dict) else 0
        return np.asarray(x, dtype=float), int(exitflag), iterations

    def foot_forces(self, solution: QpSolution, R_WS: np.ndarray) -> np.ndarray:
        """(2, 4, 3) world-frame corner forces (left, right) of a solution, in N."""
        lam = solution.lam.reshape(NUM_FEET, NUM_LAMBDA_PER_FOOT)
        return np.stack([corner_forces(lam[i], R_WS[i], self.foot_mu) for i in range(NUM_FEET)])


@dataclasses.dataclass
class QpBuffers:
    """Preallocated data of one compact QP: daqp's ``H, f, A, upper, lower, sense`` and
    the dynamics rows ``D`` (nv x n) with ``bias`` (the kinematics' bias minus
    ``J_H^T f`` of a known hand force, when the assembly was given one).

    ``full_index[j]`` is the full-layout index of compact variable j; ``lambda_columns``
    the compact columns of each stance foot's edge coefficients (None in swing);
    ``hand_columns`` those of the hand force (None when fixed to zero). A has
    ``num_rows`` rows; the clearance rows start at ``clearance_row_start`` (the last
    assembly bounded ``clearance_rows_used`` of them), the torque-limit rows at
    ``torque_row_start``, and their
    matrix part is written only when a solve needs it (``torque_rows_written``).
    ``*_diagonal`` are flat indices of H's diagonal (no views are stored: a Context
    copy deep-copies the buffers and would detach them);
    ``torque_bias`` is ``B^T bias`` of the last assembly, N m.
    """

    H: np.ndarray
    f: np.ndarray
    A: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    sense: np.ndarray
    dynamics: np.ndarray
    bias: np.ndarray
    full_index: np.ndarray
    lambda_columns: tuple
    hand_columns: slice | None
    clearance_row_start: int = 0
    torque_row_start: int = 0
    num_rows: int = 0
    clearance_rows_used: int = 0
    vdot_diagonal: np.ndarray | None = None
    force_diagonal: np.ndarray | None = None
    hand_diagonal: np.ndarray | None = None
    torque_bias: np.ndarray | None = None
    torque_rows_written: bool = False
    # (force_regularization, hand_force_weight, min_corner_normal_force) last written
    # into the constant parts (force block of H, zero part of f, lambda lower bounds).
    constants: tuple | None = None


@dataclasses.dataclass
class QpWorkspace:
    """One ``QpBuffers`` per (left stance, right stance, hand in QP) configuration and
    the key of the one the last ``assemble`` filled."""

    layouts: dict
    active: tuple
