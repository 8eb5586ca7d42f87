"""Real, cheap sweep workers: what the runner's tests and ``bench-sweep`` run.

Each worker is a top-level function ``f(case: dict) -> dict`` that builds what
it needs from the case, so it runs the same in this process, in a spawned
worker process or on a Ray node.

- :func:`capture_point_push`: a Drake closed loop, the reduced model of a push
  experiment: the LIPM (a continuous ``LinearSystem``) under a 1 kHz Python
  capture-point ZMP controller saturated at the support edge, pushed for a
  fixed duration; the largest survived push force is found with
  :func:`~drake_handmpc.sweeps.push_protocol.bisect_max_force`. It has a closed
  form (:func:`bang_bang_max_force`) to check against. 0.2-1 s per case.
- :func:`lipm_preview_tracking`: numpy only, a receding-horizon ZMP preview
  controller (paper eq. 4 predictions) walking a ZMP staircase, re-solved every
  step. Raises ``ConfigError`` for an invalid case (e.g. a negative CoM height):
  the failing case of the tests.
- :func:`misbehaving_worker`: ends its process abruptly (``os._exit``, as a
  crash in compiled code would) or returns a NaN when the case asks.

``python -m drake_handmpc.sweeps.workers --out DIR`` runs a small
preview-tracking sweep through the runner; the tests interrupt it with signals.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

from drake_handmpc.core.lipm import GRAVITY, discrete_lipm, prediction_matrices
from drake_handmpc.core.validation import (
    require_nonnegative,
    require_positive,
    require_positive_int,
)

# --------------------------------------------------------------------------- Drake closed loop


def capture_point_zmp(com_position, com_velocity, omega, gain, half_width):
    """The saturated capture-point ZMP law ``u = sat((1 + k/w) xi)``, ``xi = c + cd/w``.

    Unsaturated, the capture point obeys ``xi_dot = -k xi``; saturated at the
    support edge it still decreases whenever ``|xi| < half_width``, so a state
    is recovered exactly when its capture point lies inside the support.

    Args:
        com_position: CoM position c in metres (relative to the support centre).
        com_velocity: CoM velocity in m/s.
        omega: LIPM natural frequency sqrt(g / h) in 1/s.
        gain: capture-point convergence rate k in 1/s.
        half_width: support half-width a in metres (the ZMP bound).

    Returns:
        The commanded ZMP in metres, within [-a, a].
    """
    capture_point = com_position + com_velocity / omega
    return float(np.clip((1.0 + gain / omega) * capture_point, -half_width, half_width))


def bang_bang_max_force(mass, com_height, half_width, push_duration) -> float:
    """Largest survivable push force, in newtons, for a ZMP held at the support edge.

    With the ZMP at ``a`` from the push's start, ``e = xi - a`` obeys
    ``e_dot = w e + F / (m w)`` from ``e(0) = -a``; recovery needs ``e(T) <= 0``:
    ``F* = m w^2 a e^{wT} / (e^{wT} - 1)``, which tends to the impulse limit
    ``F* T = m w a`` as T -> 0. A finite-gain controller starts unsaturated and
    so recovers slightly less; this is the upper bound it approaches.

    Args:
        mass: robot mass in kilograms.
        com_height: CoM height in metres.
        half_width: support half-width in metres.
        push_duration: push duration in seconds.
    """
    m = require_positive("mass", mass)
    a = require_positive("half_width", half_width)
    T = require_positive("push_duration", push_duration)
    omega = math.sqrt(GRAVITY / require_positive("com_height", com_height))
    growth = math.exp(omega * T)
    return m * omega**2 * a * growth / (growth - 1.0)


def _build_push_diagram(mass, com_height, half_width, gain, control_period, push_force,
                        push_duration, sim_duration):
    """The LIPM + controller + push Diagram and its plant (built per simulation)."""
    from pydrake.systems.framework import DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import LinearSystem, Multiplexer, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    omega = math.sqrt(GRAVITY / com_height)

    class CapturePointZmpController(LeafSystem):
        """A 1 kHz zero-order-hold capture-point ZMP controller.

        .. pydrake_system::

            name: CapturePointZmpController
            input_ports:
            - com_state
            output_ports:
            - zmp_command
        """

        def __init__(self):
            super().__init__()
            self._com_state_port = self.DeclareVectorInputPort("com_state", 2)
            state_index = self.DeclareDiscreteState(1)
            self.DeclarePeriodicDiscreteUpdateEvent(control_period, 0.0, self._update)
            self._zmp_port = self.DeclareStateOutputPort("zmp_command", state_index)

        def _update(self, context, discrete_state):
            c, cd = self._com_state_port.Eval(context)
            discrete_state.set_value(
                [capture_point_zmp(c, cd, omega, gain, half_width)]
            )

    builder = DiagramBuilder()
    # state [c, cd]; inputs [zmp u, push force F]: cdd = w^2 (c - u) + F / m.
    A = np.array([[0.0, 1.0], [omega**2, 0.0]])
    B = np.array([[0.0, 0.0], [-(omega**2), 1.0 / mass]])
    plant = builder.AddSystem(LinearSystem(A, B, np.eye(2), np.zeros((2, 2))))
    controller = builder.AddSystem(CapturePointZmpController())
    end = max(sim_duration, push_duration) + 1.0
    push = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        [0.0, push_duration, end], np.array([[push_force, 0.0, 0.0]])
    )))
    mux = builder.AddSystem(Multiplexer([1, 1]))
    builder.Connect(plant.get_output_port(), controller.get_input_port())
    builder.Connect(controller.get_output_port(), mux.get_input_port(0))
    builder.Connect(push.get_output_port(), mux.get_input_port(1))
    builder.Connect(mux.get_output_port(), plant.get_input_port())
    return builder.Build(), plant


def simulate_push(case: dict, push_force: float) -> dict:
    """One closed-loop push on the LIPM; recovered iff the final capture point is inside.

    The run stops at the fall: once the capture point is outside the support (``|xi| >
    a``) the ZMP, held at the edge, cannot bring it back (``xi_dot = w (xi - u) + F / (m
    w) > 0`` for ``xi > a >= u`` and a push ``F >= 0``; mirrored for ``xi < -a``), so the
    verdict is the one the run's end would give, and a
    :class:`~drake_handmpc.stations.falls.FallStop` monitor ends the simulation there.

    Args:
        case: the parameters of :func:`capture_point_push`.
        push_force: the push force in newtons, held for ``push_duration_s``.

    Returns:
        ``{"survived", "final_capture_point_m", "fall_time_s"}``: the capture point where
        the run ended (m) and the time it left the support (s; None when it did not).
    """
    from pydrake.systems.analysis import Simulator

    from drake_handmpc.stations.falls import FallStop

    params = _push_params(case)
    diagram, plant = _build_push_diagram(
        params["mass_kg"], params["com_height_m"], params["support_half_width_m"],
        params["gain_per_s"], params["control_period_s"], push_force,
        params["push_duration_s"], params["sim_duration_s"],
    )
    simulator = Simulator(diagram)
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(1e-8)
    integrator.set_maximum_step_size(params["control_period_s"])
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    omega = math.sqrt(GRAVITY / params["com_height_m"])

    def capture_point() -> float:
        c, cd = plant_context.get_continuous_state_vector().CopyToVector()
        return float(c + cd / omega)

    def fallen(_root) -> bool:
        xi = capture_point()
        return not (np.isfinite(xi) and abs(xi) <= params["support_half_width_m"])

    fall_stop = FallStop(fallen, plant, margin_s=0.0)
    simulator.set_monitor(fall_stop)
    simulator.Initialize()
    simulator.AdvanceTo(params["sim_duration_s"])
    final = capture_point()
    survived = bool(np.isfinite(final) and abs(final) < params["support_half_width_m"])
    return {"survived": survived, "final_capture_point_m": final,
            "fall_time_s": fall_stop.fall_time_s}


_PUSH_DEFAULTS = {
    "mass_kg": 62.5,
    "com_height_m": 0.78,
    "support_half_width_m": 0.1,
    "gain_per_s": 20.0,
    "control_period_s": 0.001,
    "push_duration_s": 0.1,
    "sim_duration_s": 2.0,
    "force_tol_n": 2.0,
}


def _push_params(case: dict) -> dict:
    params = {**_PUSH_DEFAULTS, **case}
    for key in ("mass_kg", "com_height_m", "support_half_width_m", "control_period_s",
                "push_duration_s", "sim_duration_s", "force_tol_n"):
        params[key] = require_positive(key, params[key])
    params["gain_per_s"] = require_nonnegative("gain_per_s", params["gain_per_s"])
    return params


def capture_point_push(case: dict) -> dict:
    """Worker: the largest push force (and impulse) the LIPM closed loop survives.

    Case keys (all optional, defaults in ``_PUSH_DEFAULTS``): ``mass_kg``,
    ``com_height_m``, ``support_half_width_m`` (m), ``gain_per_s`` (1/s),
    ``control_period_s``, ``push_duration_s``, ``sim_duration_s`` (s),
    ``force_tol_n`` (N, the bisection tolerance).

    Returns:
        ``max_force_n``, ``max_impulse_ns``, the closed-form bound
        ``bang_bang_force_n``, ``n_simulations`` and the bisection ``history``.
    """
    from drake_handmpc.sweeps.push_protocol import bisect_max_force

    params = _push_params(case)
    bound = bang_bang_max_force(params["mass_kg"], params["com_height_m"],
                                params["support_half_width_m"], params["push_duration_s"])
    # No push (0 N) from rest at the support centre is always recovered, so lo
    # need not be simulated; 1.5x the bang-bang bound is never survived.
    value, history = bisect_max_force(
        lambda force: simulate_push(params, force)["survived"],
        lo=0.0, hi=1.5 * bound, tol=params["force_tol_n"], check_lo=False,
    )
    return {
        "max_force_n": value,
        "max_impulse_ns": value * params["push_duration_s"],
        "bang_bang_force_n": bound,
        "n_simulations": len(history),
        "history": history,
    }


# --------------------------------------------------------------------------- numpy kernel


def lipm_preview_tracking(case: dict) -> dict:
    """Worker: a receding-horizon ZMP preview controller walking a ZMP staircase.

    Each step solves ``min ||Z - Z_ref||^2 + alpha ||U||^2`` over the horizon
    afresh (as an MPC does) and applies the first jerk. Deterministic.

    Case keys: ``com_height_m`` (m, > 0), ``period_s`` (s), ``horizon_steps``,
    ``n_steps`` (simulated steps), ``step_length_m`` (m, the ZMP staircase
    rise), ``steps_per_footstep``, ``jerk_weight`` (alpha, s^6).

    Returns:
        ``rms_zmp_error_m``, ``max_zmp_error_m``, ``final_com_m``.

    Raises:
        ConfigError: an invalid parameter (named), e.g. ``com_height_m <= 0``.
    """
    period = require_positive("period_s", case.get("period_s", 0.1))
    horizon = require_positive_int("horizon_steps", case.get("horizon_steps", 16))
    n_steps = require_positive_int("n_steps", case.get("n_steps", 200))
    per_footstep = require_positive_int("steps_per_footstep", case.get("steps_per_footstep", 8))
    step_length = float(case.get("step_length_m", 0.2))
    alpha = require_positive("jerk_weight", case.get("jerk_weight", 1e-6))
    com_height = require_positive("com_height_m", case.get("com_height_m", 0.78))
    matrices = prediction_matrices(period, horizon, com_height)
    A, B = discrete_lipm(period)
    Pu, Ps = matrices.zmp_jerk, matrices.zmp_state
    hessian = Pu.T @ Pu + alpha * np.eye(horizon)
    state = np.zeros(3)
    errors = np.empty(n_steps)
    for k in range(n_steps):
        steps = np.arange(k + 1, k + 1 + horizon)
        reference = step_length * (steps // per_footstep)
        jerk = np.linalg.solve(hessian, Pu.T @ (reference - Ps @ state))
        state = A @ state + B * jerk[0]
        zmp = state[0] - (com_height / GRAVITY) * state[2]  # paper eq. 4
        errors[k] = zmp - step_length * ((k + 1) // per_footstep)
    return {
        "rms_zmp_error_m": float(np.sqrt(np.mean(errors**2))),
        "max_zmp_error_m": float(np.max(np.abs(errors))),
        "final_com_m": float(state[0]),
    }


def import_pydrake(case: dict) -> dict:
    """Worker: imports what :func:`capture_point_push` imports (a pool's warm-up cost)."""
    import pydrake.systems.analysis  # noqa: F401
    import pydrake.systems.primitives  # noqa: F401

    return {"pid": os.getpid()}


def resident_memory_mb() -> float:
    """This process's resident set size in MiB, from ``/proc/self/statm`` (Linux)."""
    with open("/proc/self/statm", encoding="ascii") as stream:
        resident_pages = int(stream.read().split()[1])
    return resident_pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def reduced_plant_push(case: dict) -> dict:
    """Worker: one run of the reduced closed loop of ``lipm-push`` (LIPM plant, Stage-1
    MPC, hand planner, reduced hand), pushed toward the wall; what the memory benchmark
    and its test sweep.

    The case: ``duration_s`` (simulated time, s, default 1.0), ``force_n`` (the push,
    N, default 60) starting at ``push_start_s`` (default 0.2 s) for 0.1 s. Returns
    ``fell`` and ``rss_mb_at_start``, this process's resident memory when the case
    started (so after the previous case was released), in MiB.
    """
    from drake_handmpc.core.config import PushConfig
    from drake_handmpc.running.closed_loop import run_closed_loop
    from drake_handmpc.running.reduced_loop import lipm_push_scenario

    rss = resident_memory_mb()
    duration = require_positive("duration_s", case.get("duration_s", 1.0))
    push = PushConfig(force_n=float(case.get("force_n", 60.0)),
                      start_s=float(case.get("push_start_s", 0.2)), duration_s=0.1,
                      direction=[0.0, 1.0])
    summary = run_closed_loop(lipm_push_scenario(push=push, duration_s=duration))["summary"]
    return {"fell": bool(summary["fell"]), "rss_mb_at_start": rss}


def misbehaving_worker(case: dict) -> dict:
    """Worker: echoes ``case["value"]``, or misbehaves as the case asks.

    ``case["exit"]`` true: ends the process with ``os._exit(3)``, as a crash in
    compiled code would. ``case["return_nan"]`` true: returns a NaN, which the
    runner must refuse to record as a result.
    """
    if case.get("exit"):
        os._exit(3)
    if case.get("return_nan"):
        return {"value": float("nan")}
    return {"value": case.get("value")}


# --------------------------------------------------------------------------- demo sweep


def preview_grid(n_cases: int, n_steps: int, failing: int = 0) -> list[dict]:
    """``n_cases`` preview-tracking cases (step lengths and CoM heights varied).

    Args:
        n_cases: grid size.
        n_steps: simulated steps per case (sets the cost per case).
        failing: how many extra cases with an invalid (negative) CoM height.
    """
    grid = [
        {"step_length_m": 0.05 + 0.01 * (i % 20), "com_height_m": 0.7 + 0.01 * (i // 20),
         "n_steps": n_steps}
        for i in range(n_cases)
    ]
    grid += [{"step_length_m": 0.1, "com_height_m": -0.5 - i, "n_steps": n_steps}
             for i in range(failing)]
    return grid


def main(argv=None) -> int:
    """A small preview-tracking sweep through the runner (used by the signal tests)."""
    from drake_handmpc.sweeps.runner import add_executor_arguments, run_sweep_cli

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--n-cases", type=int, default=24)
    parser.add_argument("--n-steps", type=int, default=2000, help="steps per case")
    parser.add_argument("--failing", type=int, default=0, help="extra failing cases")
    add_executor_arguments(parser)
    args = parser.parse_args(argv)
    grid = preview_grid(args.n_cases, args.n_steps, args.failing)
    results, code = run_sweep_cli(
        # By name: run as ``python -m``, this module is __main__, which workers cannot import.
        grid, "drake_handmpc.sweeps.workers:lipm_preview_tracking", args.out, args,
        sweep_name="preview-demo", sweep_fingerprint={"n_steps": args.n_steps},
    )
    if results is None:
        return code
    print(f"{len(results.ok)} ok, {len(results.failed)} failed of {results.n_cases}"
          f" -> {results.out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
