"""Whole-body controller benchmark: tick cost split and real-time factor of closed loops.

One module of about 690 lines on purpose: one command whose runs, replays, summaries and
printout all read the same per-run record, so its layout is defined in one place.

For each scenario (by default ``walk_in_place`` for 10 s, then ``stand``) the shipped
scenario diagram (``simulation.build_diagram``: plant with point contact, MPC, sensor,
controller) is simulated and timed, once per controller dynamics (``--dynamics``:
Drake's MultibodyPlant calls, the reference, and Pinocchio; runs alternate between
them so both see the same machine load). Reported per run:

- the controller tick's wall time split into kinematics, assembly (tasks + QP matrices)
  and solve (daqp), median / p90 / mean over every tick, measured inside the closed
  loop (so the plant step shares the CPU caches with it);
- the same tick replayed on the logged robot states in a standalone controller context
  (``replay``), which isolates the controller from the simulation;
- the real-time factor (simulated time / wall time), the CPU real-time factor
  (simulated time / process CPU time, less sensitive to other processes on a shared
  machine), the 1-minute load average before and after, whether the robot fell, and the
  QP failure count;
- where a simulated step's wall time goes: the tick, and the rest split by replays of
  the plant open loop (``plant_step_replay``): the plant's step alone, the wrist force
  sensor (the station's one other system updated every step), the cost of dispatching a
  do-nothing Python update every step, and what remains (loggers, the 10 Hz MPC, the
  framework); the plant-only limit (time step / the plant's step alone) and the loop's
  real-time factor as a fraction of it. The same split in process CPU time (the loop's
  CPU time per step, the replays' CPU medians) is printed beside it: on a machine shared
  with other processes wall times include waiting for a core, CPU times do not.

Each scenario runs ``--runs`` times per discrete contact approximation
(``--contact-approximations``, default: the scenario's own, then TAMSI); results report
every run and the medians over runs.

Targets, printed and never asserted: tick median <= 0.2 ms in the loop, and the loop at
>= 50 % of the plant-only limit. ``results.json`` says for each whether it was met; the
figure ``tick_times.png`` shows the tick time distributions.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from drake_handmpc.core.validation import require_positive, require_positive_int

DISCRETE_CONTACT_APPROXIMATIONS = ("sap", "tamsi", "similar", "lagged")
DYNAMICS = ("drake", "pinocchio")
TICK_TARGET_MS = 0.2
PLANT_LIMIT_FRACTION_TARGET = 0.5
REPLAY_EXTRAS = ("hand_force_sensor", "python_update")
PARTS = ("kinematics", "assembly", "solve")  # the controller's own work
# Columns of WholeBodyController.tick_timings: inputs, kinematics, assembly, solve, total.


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drake_handmpc.core.validation import positive_float_arg, positive_int_arg

    parser.add_argument("--out", default="out/bench_wbc", help="output folder")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument("--scenarios", nargs="+", default=["walk_in_place", "stand"],
                        help="shipped scenario names to time (default: walk_in_place stand)")
    parser.add_argument("--duration", type=positive_float_arg, default=10.0,
                        help="simulated seconds per scenario (default 10)")
    parser.add_argument("--replay-ticks", type=positive_int_arg, default=2000,
                        help="logged states replayed through a standalone tick (default 2000)")
    parser.add_argument("--runs", type=positive_int_arg, default=3,
                        help="closed-loop runs per scenario and approximation (default 3)")
    parser.add_argument("--contact-approximations", nargs="+", default=None,
                        choices=sorted(DISCRETE_CONTACT_APPROXIMATIONS),
                        help="discrete contact solvers to time (default: the scenario's "
                             "own, then tamsi)")
    parser.add_argument("--dynamics", nargs="+", default=None,
                        choices=DYNAMICS,
                        help="controller dynamics to time side by side, runs alternating "
                             "(default: drake, and pinocchio too where the optional 'pin' "
                             "package is installed)")


def _available_dynamics() -> list[str]:
    """``drake``, and ``pinocchio`` where its optional package is installed."""
    import importlib.util

    return ["drake"] + (["pinocchio"] if importlib.util.find_spec("pinocchio") else [])


def _stats_ms(samples_s: np.ndarray) -> dict:
    if samples_s.size == 0:
        return {"median_ms": None, "p90_ms": None, "mean_ms": None, "count": 0}
    return {
        "median_ms": float(np.median(samples_s) * 1e3),
        "p90_ms": float(np.percentile(samples_s, 90) * 1e3),
        "mean_ms": float(np.mean(samples_s) * 1e3),
        "count": int(samples_s.size),
    }


def _split_stats(timings_s: np.ndarray) -> dict:
    """Statistics of a (ticks, 5) ``tick_timings`` array.

    ``compute`` is kinematics + assembly + solve; ``total`` the whole tick including
    input evaluation (which runs upstream systems) and state bookkeeping.
    """
    timings_s = np.asarray(timings_s).reshape(-1, 5)
    result = {part: _stats_ms(timings_s[:, i + 1]) for i, part in enumerate(PARTS)}
    result["inputs"] = _stats_ms(timings_s[:, 0])
    result["compute"] = _stats_ms(timings_s[:, 1:4].sum(axis=1))
    result["total"] = _stats_ms(timings_s[:, 4])
    return result


def run_closed_loop(scenario_name: str, duration_s: float, progress: bool = True,
                    contact_approximation: str | None = None,
                    dynamics: str | None = None) -> dict:
    """Simulates one shipped scenario and returns its timing record (library: no prints).

    Args:
        scenario_name: a shipped scenario (``scenario.list_scenarios``).
        duration_s: simulated time, in seconds.
        progress: show a tqdm bar.
        contact_approximation: the plant's discrete contact approximation ("sap",
            "tamsi", ...); None keeps the scenario's.
        dynamics: the controller's ``whole_body.dynamics`` ("drake", "pinocchio");
            None keeps the scenario's.

    The record holds the run's real-time factors (wall and CPU), fall verdict, QP
    counts, the in-loop tick timings (``tick``) and the raw arrays under ``_timings_s``
    and ``_states``.
    """
    from pydrake.systems.analysis import Simulator

    from drake_handmpc.running.simulation import build_diagram
    from drake_handmpc.scenarios.scenario import load_scenario
    from drake_handmpc.stations.falls import fell_from_log

    duration_s = require_positive("duration", duration_s)
    simulation = {"duration_s": duration_s}
    if contact_approximation is not None:
        simulation["plant_config"] = {"discrete_contact_approximation": contact_approximation}
    override = {"simulation": simulation}
    if dynamics is not None:
        override["whole_body"] = {"dynamics": dynamics}
    scenario = load_scenario(None, scenario_name, json.dumps(override))
    diagram, handles = build_diagram(scenario)
    plant, controller = handles.plant, handles.controller
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(root), handles.q0)
    chunk = 0.1
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(duration_s / chunk), desc=scenario_name, unit="x0.1s",
                   leave=False)
    error = ""
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    cpu_start = time.process_time()
    try:
        simulator.Initialize()
        t = 0.0
        while t < duration_s - 1e-12:
            t = min(t + chunk, duration_s)
            simulator.AdvanceTo(t)
            if bar is not None:
                bar.update(1)
    except RuntimeError as exc:  # a failed physics step or solver: recorded, not raised
        error = f"{type(exc).__name__}: {exc}"
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    load_after = os.getloadavg()[0]
    sim_time = root.get_time()
    controller_context = controller.GetMyContextFromRoot(root)
    timings = controller.tick_timings(controller_context)
    status = controller.GetOutputPort("controller_status").Eval(controller_context)
    fall_log = handles.loggers["fall_signals"].FindLog(root)
    fall_signals = fall_log.data().T
    fell, fall_time = fell_from_log(fall_signals[:, 0], fall_signals[:, 1],
                                    fall_log.sample_times())
    state_log = handles.loggers["state"].FindLog(root)
    actuation_log = handles.loggers["actuation"].FindLog(root)
    ticks = timings.shape[0]
    plant_config = scenario.simulation.plant_config
    step_ms = wall / max(1, round(sim_time / plant_config.time_step)) * 1e3
    return {
        "scenario": scenario_name,
        "contact_model": plant_config.contact_model,
        "discrete_contact_approximation": plant_config.discrete_contact_approximation,
        "dynamics": scenario.whole_body.dynamics,
        "time_step_s": plant_config.time_step,
        "sim_time_s": float(sim_time),
        "wall_time_s": float(wall),
        "cpu_time_s": float(cpu),
        "real_time_factor": float(sim_time / wall) if wall > 0 else 0.0,
        "cpu_real_time_factor": float(sim_time / cpu) if cpu > 0 else 0.0,
        "load_average_1min": [float(load_before), float(load_after)],
        "fell": bool(fell or error),
        "fall_time_s": None if fall_time is None else float(fall_time),
        "error": error,
        "qp_solves": int(status.solve_count),
        "qp_failures": int(status.failure_count),
        "gravity_fallbacks": int(status.gravity_fallback_count),
        "tick": _split_stats(timings),
        "cpu_step_ms": float(cpu / max(1, round(sim_time / plant_config.time_step))
                             * 1e3),
        # Where each simulated step's wall time goes: the controller's tick (mean) and
        # the rest (plant step, other systems, logging, the framework), in ms.
        "step_budget_ms": {
            "step_mean": float(step_ms),
            "tick_mean": float(timings[:, 4].mean() * 1e3) if ticks else None,
            "rest_mean": float(step_ms - timings[:, 4].mean() * 1e3) if ticks else None,
        },
        "_timings_s": timings,
        "_states": state_log.data().T.copy(),
        "_actuations": actuation_log.data().T.copy(),
        "_log_times": state_log.sample_times().copy(),
        "_scenario": scenario,
        "_plant": plant,
        "_q0": handles.q0,
    }


def replay_ticks(record: dict, max_ticks: int) -> dict:
    """Runs the tick on logged states in a standalone controller context; timing split.

    The com reference is the logged state's own CoM (tracking error does not change the
    work per tick) and the feet are in double support; this isolates the controller's
    cost from the simulation sharing the CPU.
    """
    from drake_handmpc.stations import humanoid
    from drake_handmpc.whole_body.controller import WholeBodyController

    plant = record["_plant"]
    states = record["_states"]
    states = states[np.all(np.isfinite(states), axis=1)]
    if states.shape[0] == 0:
        return _split_stats(np.zeros((0, 5)))
    controller = WholeBodyController(plant, record["_scenario"].whole_body, record["_q0"],
                                     humanoid.SOLE_CORNERS_IN_SOLE,
                                     hand=record["_scenario"].hand.side)
    context = controller.CreateDefaultContext()
    nq = plant.num_positions()
    plant_context = plant.CreateDefaultContext()
    state_port = controller.GetInputPort("robot_state")
    com_port = controller.GetInputPort("com_desired")
    picks = np.resize(np.arange(states.shape[0]), max_ticks)
    for index in picks:
        x = states[index]
        plant.SetPositions(plant_context, x[:nq])
        com = plant.CalcCenterOfMassPositionInWorld(plant_context)
        state_port.FixValue(context, x)
        com_port.FixValue(context, np.r_[com, np.zeros(6)])
        context.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(context))
    return _split_stats(controller.tick_timings(context))


class _PythonUpdate:
    """A LeafSystem whose periodic update does nothing (built lazily: pydrake import)."""

    @staticmethod
    def make(period_s: float):
        from pydrake.systems.framework import LeafSystem

        class PythonUpdate(LeafSystem):
            def __init__(self):
                super().__init__()
                self.DeclareDiscreteState(1)
                self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

            def _update(self, context, discrete_state):
                pass

        return PythonUpdate()


def plant_step_replay(record: dict, max_steps: int, window_s: float = 0.1,
                      extras: tuple = ()) -> dict:
    """The plant's step alone: the scenario's plant (same config, ground, wall) driven
    open loop by the run's logged actuation (zero-order hold) from logged states.

    ``extras`` adds systems beside the plant, to time what each adds to a step:
    "hand_force_sensor" (the station's wrist sensor, with its every-step touch count,
    on the plant's contact results) and "python_update" (a Python LeafSystem whose
    update, every control period, does nothing: the cost of the dispatch alone).

    Windows of ``window_s`` start at logged samples spread over the run, up to
    ``max_steps`` steps in all; each is simulated by its own Simulator with only the
    plant and a TrajectorySource, so the steps run back to back with warm caches. To
    compare with the ``rest`` of a closed-loop step, where the controller runs in
    between. Returns per-step wall-time statistics in ms (``count`` = steps).
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from drake_handmpc.stations.station import add_scenario_plant

    times, states, actuations = record["_log_times"], record["_states"], record["_actuations"]
    rows = min(times.shape[0], states.shape[0], actuations.shape[0])
    times, states, actuations = times[:rows], states[:rows], actuations[:rows]
    dt = record["time_step_s"]
    steps_per_window = max(1, round(window_s / dt))
    # A run with a non-finite sample is not replayed: the actuation's zero-order hold
    # would carry it into the plant (a Drake assertion, not an exception).
    empty = {**_stats_ms(np.zeros(0)), "cpu_median_ms": None, "cpu_mean_ms": None}
    if rows == 0 or not (np.all(np.isfinite(states)) and np.all(np.isfinite(actuations))):
        return empty
    usable = np.flatnonzero(times <= times[-1] - window_s)
    if len(usable) == 0:
        return empty
    windows = max(1, min(len(usable), max_steps // steps_per_window))
    starts = usable[np.linspace(0, len(usable) - 1, windows).round().astype(int)]

    unknown = set(extras) - set(REPLAY_EXTRAS)
    if unknown:
        raise ValueError(f"extras {sorted(unknown)!r} must be among {REPLAY_EXTRAS}")
    scenario = record["_scenario"]
    builder = DiagramBuilder()
    plant, _, instance, _ = add_scenario_plant(builder, scenario)
    source = builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold(times, actuations.T)))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    period = scenario.whole_body.control_period_s
    if "hand_force_sensor" in extras:
        from drake_handmpc.hand.force_sensor import HandForceSensor

        sim = scenario.simulation
        sensor = builder.AddSystem(HandForceSensor(
            plant, plant.GetBodyByName(f"{scenario.hand.side}_hand", instance),
            noise_std_n=sim.hand_force_noise_std_n, bias_n=sim.hand_force_bias_n,
            random_seed=sim.random_seed, sample_period_s=period))
        builder.Connect(plant.get_contact_results_output_port(),
                        sensor.get_contact_results_input_port())
    if "python_update" in extras:
        builder.AddSystem(_PythonUpdate.make(period))
    diagram = builder.Build()
    samples, cpu_samples = [], []
    for index in starts:
        context = diagram.CreateDefaultContext()
        context.SetTime(float(times[index]))
        plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(context),
                                        states[index])
        simulator = Simulator(diagram, context)
        simulator.Initialize()
        start = time.perf_counter()
        cpu_start = time.process_time()
        try:
            simulator.AdvanceTo(float(times[index]) + steps_per_window * dt)
        except RuntimeError:
            continue  # an open-loop window that the solver rejects is not timed
        samples.append(np.full(steps_per_window,
                               (time.perf_counter() - start) / steps_per_window))
        cpu_samples.append(np.full(steps_per_window,
                                   (time.process_time() - cpu_start) / steps_per_window))
    result = _stats_ms(np.concatenate(samples) if samples else np.zeros(0))
    # Process CPU time per step (other processes on a shared machine do not count).
    cpu = _stats_ms(np.concatenate(cpu_samples) if cpu_samples else np.zeros(0))
    result["cpu_median_ms"], result["cpu_mean_ms"] = cpu["median_ms"], cpu["mean_ms"]
    return result


def _median_of(records: list[dict], *keys):
    values = []
    for record in records:
        value = record
        for key in keys:
            value = value[key]
        if value is not None:
            values.append(value)
    return float(np.median(values)) if values else None


def summarize_group(records: list[dict]) -> dict:
    """Medians over the runs of one (scenario, approximation): real-time factors and the
    per-run in-loop tick medians (``tick_median_ms`` per part, median over runs)."""
    first = records[0]
    parts = ("inputs",) + PARTS + ("compute", "total")
    return {
        "scenario": first["scenario"],
        "discrete_contact_approximation": first["discrete_contact_approximation"],
        "dynamics": first.get("dynamics"),
        "time_step_ms": first["time_step_s"] * 1e3,
        "runs": len(records),
        "real_time_factor_median": _median_of(records, "real_time_factor"),
        "real_time_factors": [r["real_time_factor"] for r in records],
        "cpu_real_time_factor_median": _median_of(records, "cpu_real_time_factor"),
        "cpu_real_time_factors": [r["cpu_real_time_factor"] for r in records],
        "load_average_1min": [r["load_average_1min"] for r in records],
        "fell_any": any(r["fell"] for r in records),
        "qp_failures_max": max(r["qp_failures"] for r in records),
        "tick_median_ms": {part: _median_of(records, "tick", part, "median_ms")
                           for part in parts},
        "tick_p90_ms": {part: _median_of(records, "tick", part, "p90_ms") for part in parts},
        "replay": first.get("replay"),
        "step_budget_ms": {key: _median_of(records, "step_budget_ms", key)
                           for key in ("step_mean", "tick_mean", "rest_mean")},
        "plant_step_standalone": first.get("plant_step"),
        "rest_split_ms": first.get("rest_split_ms"),
        "plant_limit_fraction": _plant_limit_fraction(
            _median_of(records, "step_budget_ms", "step_mean"), first.get("rest_split_ms")),
        "cpu_split_ms": first.get("cpu_split_ms"),
        "plant_limit_fraction_cpu": _plant_limit_fraction(
            _median_of(records, "cpu_step_ms"), first.get("cpu_split_ms")),
    }


def rest_split(step_replays: dict, rest_mean_ms: float | None) -> dict | None:
    """The rest of a closed-loop step split by the replays (means, ms per step): the plant
    alone, what the wrist sensor adds, what a do-nothing Python update adds, and what
    remains of ``rest_mean_ms`` (loggers, the 10 Hz MPC, the framework). Differences of
    separately timed replays: on a loaded machine a part can come out negative."""
    plant = (step_replays.get("plant") or {}).get("mean_ms")
    if plant is None or rest_mean_ms is None:
        return None
    sensor = (step_replays.get("plant+hand_force_sensor") or {}).get("mean_ms")
    update = (step_replays.get("plant+python_update") or {}).get("mean_ms")
    split = {"plant": plant,
             "hand_force_sensor": None if sensor is None else sensor - plant,
             "python_update_dispatch": None if update is None else update - plant}
    split["other"] = rest_mean_ms - sum(v for v in split.values() if v is not None)
    return split


def rest_split_cpu(step_replays: dict, cpu_step_ms: float | None) -> dict | None:
    """The same split in process CPU time per step (medians of the replays' windows,
    robust to other processes on a shared machine): the loop's CPU per step
    (``cpu_time_s`` / steps, controller included), the plant alone, what the wrist sensor
    and a do-nothing Python update add, and the loop's remainder (controller, loggers,
    the MPC, the framework)."""
    plant = (step_replays.get("plant") or {}).get("cpu_median_ms")
    if plant is None or cpu_step_ms is None:
        return None

    def added(name):
        value = (step_replays.get(name) or {}).get("cpu_median_ms")
        return None if value is None else value - plant

    split = {"loop_step": cpu_step_ms, "plant": plant,
             "hand_force_sensor": added("plant+hand_force_sensor"),
             "python_update_dispatch": added("plant+python_update")}
    split["controller_and_other"] = cpu_step_ms - sum(
        split[key] for key in ("plant", "hand_force_sensor", "python_update_dispatch")
        if split[key] is not None)
    return split


def _plant_limit_fraction(step_mean_ms, split) -> float | None:
    """The loop's speed as a fraction of the plant-only limit: plant step alone / the
    closed loop's step (both ms of wall time per step), i.e. RTF / (dt / plant step)."""
    if not step_mean_ms or not split or not split.get("plant"):
        return None
    return float(split["plant"] / step_mean_ms)


def _figure(groups: list[dict], first_runs: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for record in first_runs:
        total_ms = record["_timings_s"][:, 4] * 1e3
        total_ms = total_ms[total_ms > 0.0]
        if total_ms.size:
            # Log-spaced bins: the bulk sits near 0.5 ms, preempted ticks (the OS time
            # slice on a shared machine) at several ms.
            bins = np.geomspace(max(0.05, total_ms.min()), max(1.0, total_ms.max()), 80)
            axes[0].hist(total_ms, bins=bins, histtype="step",
                         label=f"{record['scenario']} {record['discrete_contact_approximation']}")
    axes[0].set_xscale("log")
    axes[0].set_yscale("log")
    axes[0].axvline(TICK_TARGET_MS, color="k", linestyle="--", label=f"target {TICK_TARGET_MS} ms")
    axes[0].set_xlabel("whole controller tick wall time in the loop, first run [ms]")
    axes[0].set_ylabel("ticks")
    axes[0].legend(fontsize=7)
    labels = []
    bottoms = np.zeros(2 * len(groups))
    for i, part in enumerate(("inputs",) + PARTS):
        values = []
        for group in groups:
            values.append(group["tick_median_ms"][part] or 0.0)
            values.append((group["replay"] or {}).get(part, {}).get("median_ms") or 0.0)
        axes[1].bar(np.arange(len(values)), values, bottom=bottoms, label=part,
                    color=f"C{i}")
        bottoms += np.asarray(values)
    for group in groups:
        name = f"{group['scenario']}\n{group['discrete_contact_approximation']}"
        labels += [f"{name}\nin loop", f"{name}\nreplay"]
    axes[1].axhline(TICK_TARGET_MS, color="k", linestyle="--")
    axes[1].set_xticks(np.arange(len(labels)), labels, fontsize=7)
    axes[1].set_ylabel("median per part [ms] (in loop: median over runs)")
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _approximations(requested) -> list:
    """The contact approximations to time: the request, or the scenario's then tamsi."""
    if requested:
        return list(dict.fromkeys(requested))
    return [None, "tamsi"]


def run(args) -> int:
    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.scenarios.scenario import list_scenarios

    shipped = list_scenarios()
    unknown = [name for name in args.scenarios if name not in shipped]
    if unknown or len(set(args.scenarios)) != len(args.scenarios):
        raise ConfigError(f"--scenarios {args.scenarios!r} must name shipped scenarios, each "
                          f"once; known: {sorted(shipped)}")
    duration = require_positive("--duration", args.duration)
    replay = require_positive_int("--replay-ticks", args.replay_ticks)
    runs = require_positive_int("--runs", args.runs)
    dynamics = list(dict.fromkeys(getattr(args, "dynamics", None) or _available_dynamics()))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    groups, first_runs, all_runs = [], [], []
    for name in args.scenarios:
        seen = set()
        for approximation in _approximations(args.contact_approximations):
            # Runs alternate between the dynamics: both see the same load over time.
            by_dynamics = {kind: [] for kind in dynamics}
            for _ in range(runs):
                for kind in dynamics:
                    by_dynamics[kind].append(run_closed_loop(
                        name, duration, progress=not args.no_progress,
                        contact_approximation=approximation, dynamics=kind))
            reference = by_dynamics[dynamics[0]][0]
            actual = reference["discrete_contact_approximation"]
            if actual in seen:  # the scenario's own was also requested by name
                continue
            seen.add(actual)
            # The plant replays do not depend on the controller: timed once, shared.
            window = min(0.1, duration / 2.0)
            step_replays = {"plant": plant_step_replay(reference, replay, window_s=window)}
            for extra in REPLAY_EXTRAS:
                step_replays[f"plant+{extra}"] = plant_step_replay(
                    reference, replay, window_s=window, extras=(extra,))
            for kind in dynamics:
                records = by_dynamics[kind]
                records[0]["replay"] = replay_ticks(records[0], replay)
                records[0]["plant_step"] = step_replays["plant"]
                records[0]["plant_step_replays"] = step_replays
                records[0]["rest_split_ms"] = rest_split(
                    step_replays, _median_of(records, "step_budget_ms", "rest_mean"))
                records[0]["cpu_split_ms"] = rest_split_cpu(
                    step_replays, _median_of(records, "cpu_step_ms"))
                groups.append(summarize_group(records))
                first_runs.append(records[0])
                all_runs += records
    _figure(groups, first_runs, out / "tick_times.png")

    def public(record):
        return {k: v for k, v in record.items() if not k.startswith("_")}

    targets = {
        "tick_median_ms_max": TICK_TARGET_MS,
        "plant_limit_fraction_min": PLANT_LIMIT_FRACTION_TARGET,
        "note": "tick = whole controller update (inputs + compute + bookkeeping); "
                "compute = kinematics + assembly + solve; medians over runs; the "
                "plant-limit fraction is the plant's step alone / the loop's step (wall "
                "time, which depends on the machine's load: load_average_1min)",
        "walk_in_place": {},
    }
    for group in groups:
        if group["scenario"] != "walk_in_place":
            continue
        key = f"{group['discrete_contact_approximation']}/{group['dynamics']}"
        fraction = group["plant_limit_fraction"]
        total = group["tick_median_ms"]["total"]
        targets["walk_in_place"][key] = {
            "tick_total_median_met_in_loop": total is not None and total <= TICK_TARGET_MS,
            "plant_limit_fraction_met": bool(
                fraction is not None and fraction >= PLANT_LIMIT_FRACTION_TARGET
                and not group["fell_any"]),
            "plant_limit_fraction_cpu_met": bool(
                (group["plant_limit_fraction_cpu"] or 0.0) >= PLANT_LIMIT_FRACTION_TARGET
                and not group["fell_any"]),
        }
    results = {"groups": groups, "runs": [public(r) for r in all_runs], "targets": targets}
    (out / "results.json").write_text(json.dumps(results, indent=2))

    for group in groups:
        _print_group(group)
    _print_side_by_side(groups)
    for key, flags in targets["walk_in_place"].items():
        def word(flag):
            return "met" if flag else "NOT met"

        print(f"targets [{key}]: tick median <= {TICK_TARGET_MS} ms in loop "
              f"{word(flags['tick_total_median_met_in_loop'])}; loop >= "
              f"{PLANT_LIMIT_FRACTION_TARGET:.0%} of the plant-only limit "
              f"{word(flags['plant_limit_fraction_met'])} (CPU "
              f"{word(flags['plant_limit_fraction_cpu_met'])})")
    print(f"wrote {out / 'results.json'} and {out / 'tick_times.png'}")
    return 0


def _fmt(value, pattern="{:.3f}") -> str:
    return "n/a" if value is None else pattern.format(value)


def _print_group(group: dict) -> None:
    tick = group["tick_median_ms"]
    replay_total = (group["replay"] or {}).get("total", {}).get("median_ms")
    loads = ", ".join(f"{a:.1f}-{b:.1f}" for a, b in group["load_average_1min"])
    print(
        f"{group['scenario']} [{group['discrete_contact_approximation']}, dynamics "
        f"{group['dynamics']}], {group['runs']} runs: RTF median "
        f"{group['real_time_factor_median']:.2f} (CPU RTF "
        f"{group['cpu_real_time_factor_median']:.2f}), fell={group['fell_any']}, "
        f"QP failures max {group['qp_failures_max']}, load {loads}"
    )
    parts = ", ".join(f"{part} {tick[part]:.3f}" for part in ("inputs",) + PARTS)
    print(f"  tick in loop: total median {tick['total']:.3f} ms (p90 "
          f"{group['tick_p90_ms']['total']:.3f}); compute {tick['compute']:.3f} ms "
          f"({parts} ms)" + ("" if replay_total is None
                             else f"; replay total median {replay_total:.3f} ms"))
    budget = group["step_budget_ms"]
    split = group.get("rest_split_ms")
    if budget["rest_mean"] is None:
        return
    line = (f"  per simulated step (mean, ms of wall time): {budget['step_mean']:.3f} = tick "
            f"{budget['tick_mean']:.3f} + rest {budget['rest_mean']:.3f}")
    if split:
        line += (f" (plant step alone {_fmt(split['plant'])}, hand force sensor "
                 f"{_fmt(split['hand_force_sensor'])}, a Python update's dispatch "
                 f"{_fmt(split['python_update_dispatch'])}, other {_fmt(split['other'])})")
    print(line)
    cpu = group.get("cpu_split_ms")
    if cpu:
        print(f"  per simulated step (CPU, ms): loop {cpu['loop_step']:.3f} = plant step "
              f"alone {_fmt(cpu['plant'])} + hand force sensor "
              f"{_fmt(cpu['hand_force_sensor'])} + a Python update's dispatch "
              f"{_fmt(cpu['python_update_dispatch'])} + controller and other "
              f"{_fmt(cpu['controller_and_other'])}")
    fraction = group.get("plant_limit_fraction")
    if split and split.get("plant"):
        limit = group["time_step_ms"] / split["plant"]
        print(f"  plant-only limit RTF {limit:.2f} (wall; CPU "
              + ("n/a" if not cpu else f"{group['time_step_ms'] / cpu['plant']:.2f}")
              + f"); the loop runs at {_fmt(fraction, '{:.0%}')} of it (CPU "
              f"{_fmt(group.get('plant_limit_fraction_cpu'), '{:.0%}')})")


def _print_side_by_side(groups: list[dict]) -> None:
    """Each dynamics against the first one of the same scenario and solver."""
    reference = {}
    for group in groups:
        key = (group["scenario"], group["discrete_contact_approximation"])
        if key not in reference:
            reference[key] = group
            continue
        base = reference[key]

        def ratio(a, b):
            return "n/a" if not a or not b else f"{a / b:.2f}x"

        tick, base_tick = group["tick_median_ms"], base["tick_median_ms"]
        rtf, cpu_rtf = "real_time_factor_median", "cpu_real_time_factor_median"
        print(f"side by side {key[0]} [{key[1]}]: {group['dynamics']} / {base['dynamics']}: "
              f"tick median {ratio(tick['total'], base_tick['total'])}, kinematics "
              f"{ratio(tick['kinematics'], base_tick['kinematics'])}, RTF "
              f"{ratio(group[rtf], base[rtf])}, CPU RTF {ratio(group[cpu_rtf], base[cpu_rtf])}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
