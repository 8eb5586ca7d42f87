"""The exact minimal hand shift of the capture mode, from the discrete model's prediction.

The capture mode (``mpc.terminal: capture``) asks for one ZMP shift S per axis
held from step N_D on (``S_k = 0`` for k < N_D, ``S_k = S`` after) and holds,
per axis, the ZMP rows and the terminal capture row::

    Z_lo,k - S_k <= z_k <= Z_hi,k - S_k        k = 1 .. N
    V - half <= xi_N + S <= V + half              xi_N = c_N + v_N / omega

The MPC's discrete model (``lipm.prediction_matrices``: jerk held over each
period T) gives, per axis, ``z = P_zx x0 + P_zu U`` with ``P_zu`` (N, N) lower
triangular and invertible (its diagonal is ``T^3 / 6 - h T / g``, not zero),
and ``xi_N = r_x x0 + r_u U`` with ``r_u`` the last rows of the position and
velocity jerk matrices, ``r_u = P_pu[N] + P_vu[N] / omega``.

Derivation. Let ``w`` (N,) be 1 from step N_D on and 0 before, and
``g = -r_u P_zu^-1 w``. For a plan (U, footsteps, V) with shift S, the jerk
``U' = U + S P_zu^-1 w`` moves every ZMP sample from N_D on by ``+S``, so
``z'`` meets the rows without a shift (``Z_lo <= z' <= Z_hi``) with the same
footsteps and V, and its capture point is ``xi'_N = xi_N - g S``. The map is
a bijection between the plans with shift S and the stepping-only plans, and
the terminal row becomes ``V - half <= xi'_N + (1 + g) S <= V + half``. So a
shift S exists iff some stepping-only plan ends with its capture point within
``(1 + g) |S|`` of its virtual footstep's box, and the smallest one is::

    S = -e / G,    G = 1 + g = 1 - r_u P_zu^-1 w

with ``e = xi_N - clip(xi_N, V - half, V + half)`` (signed, per axis) the
capture-point error of the stepping-only plan that brings it closest, which is
the plan the MPC itself makes with N_D = N (its terminal rows softened by a
violation weighted like the slack when no stepping plan is capturable). G is
``1 + d xi_N / d S`` of the discrete model: 20.87 at N_D = 7 of the default
16 x 0.1 s horizon, where the continuous-time estimate ``exp(omega (N - N_D)
T) - 1`` says 23.33 and leaves out the 1 (the row holds ``xi_N + S``).

What the map does not preserve: the CoM keep-out rows (``body_half_planes``,
the CoM moves with U') and the bound ``|S| <= max_slack_m``. Where the
keep-out binds the MPC asks for more than this minimum (measured on the
reduced model 0.1 s after a 110 N push toward the wall: equal to 1e-15
relative at N_D = 1..5, 1.3 %, 4.7 % and 14 % more at N_D = 6, 7, 8), and
where ``|e / G|`` exceeds the bound the MPC softens its terminal rows.
"""

from __future__ import annotations

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lipm import GRAVITY, prediction_matrices


def capture_shift_gain(period_s: float, horizon_steps: int, com_height_m: float,
                       reach_delay_steps: int) -> float:
    """G = 1 + d xi_N / d S of the discrete model (see the module docstring), dimensionless.

    Args:
        period_s: the MPC period T, s. horizon_steps: N.
        com_height_m: the LIPM height h, m. reach_delay_steps: N_D in [0, N).
    """
    N = int(horizon_steps)
    if not 0 <= int(reach_delay_steps) < N:
        raise ConfigError(f"reach_delay_steps={reach_delay_steps!r} must be in [0, {N}) "
                          "(a shift needs at least one step)")
    pred = prediction_matrices(period_s, N, com_height_m)
    omega = np.sqrt(GRAVITY / com_height_m)
    r_u = pred.position_jerk[-1] + pred.velocity_jerk[-1] / omega
    w = (np.arange(N) >= int(reach_delay_steps)).astype(float)
    return float(1.0 - r_u @ np.linalg.solve(pred.zmp_jerk, w))


def capture_point_error(plan, half_box=None) -> np.ndarray:
    """(2,) m: the plan's horizon-end capture point minus its clip to the terminal box.

    The box is the virtual footstep's conservative box when the plan has one
    (half sizes ``half_box`` (2,) in m; default half the last sample's support
    box, the same size after the start), else the last sample's support box.
    """
    lo, hi = plan.zmp_lower[-1], plan.zmp_upper[-1]
    omega = np.sqrt(GRAVITY / plan.com_position[-1, 2])
    xi = plan.com_position[-1, :2] + plan.com_velocity[-1, :2] / omega
    if plan.virtual_footstep_xy is not None:
        half = 0.5 * (hi - lo) if half_box is None else np.asarray(half_box, dtype=float)
        center = np.asarray(plan.virtual_footstep_xy, dtype=float)
        lo, hi = center - half, center + half
    return xi - np.clip(xi, lo, hi)


def minimal_capture_shift(planner, time_s: float, com_state, footholds,
                          reach_delay_steps: int) -> np.ndarray:
    """(2,) m: the smallest constant ZMP shift from N_D on that makes the state capturable.

    Exact for the planner's discrete model (module docstring): the planner's
    own stepping-only plan (``reach_delay_steps = N``) gives the capture-point
    error e, the prediction matrices give G, and the shift is ``-e / G``.
    Zero where stepping alone captures the state.

    Args:
        planner: a :class:`~drake_handmpc.walking.lipm_mpc.WalkingMpc` (its
            ``solve``, ``robot``, ``period_s``, ``horizon_steps`` and
            ``conservative_half_size``); it is copied, not changed.
        time_s, com_state, footholds: as for the planner's ``solve``.
        reach_delay_steps: N_D in [0, N).
    """
    import copy

    N = planner.horizon_steps
    gain = capture_shift_gain(planner.period_s, N, planner.robot.com_height_m,
                              reach_delay_steps)
    stepping = copy.deepcopy(planner).solve(time_s, com_state, footholds, N)
    error = capture_point_error(stepping, planner.conservative_half_size)
    return -error / gain
