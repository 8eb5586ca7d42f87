"""Whole-body controller benchmark: tick cost split and real-time factor of closed loops.

For each scenario (by default ``walk_in_place`` for 10 s, then ``stand``) the shipped
scenario diagram (``simulation.build_diagram``: plant with point contact, MPC, sensor,
controller) is simulated and timed. Reported per run:

- the controller tick's wall time split into kinematics, assembly (tasks + QP matrices)
  and solve (daqp), median / p90 / mean over every tick, measured inside the closed
  loop (so the plant step shares the CPU caches with it);
- the same tick replayed on the logged robot states in a standalone controller context
  (``replay``), which isolates the controller from the simulation;
- the real-time factor (simulated time / wall time), the CPU real-time factor
  (simulated time / process CPU time, less sensitive to other processes on a shared
  machine), the 1-minute load average before and after, whether the robot fell, and the
  QP failure count.

Each scenario runs ``--runs`` times per discrete contact approximation
(``--contact-approximations``, default: the scenario's own, then TAMSI); results report
every run and the medians over runs.

Targets: tick median <= 0.4 ms, real-time factor of walking in place
>= 1.5 with point contact. ``results.json`` says for each whether it was met; the
figure ``tick_times.png`` shows the tick time distributions.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from drake_handmpc.validation import require_positive, require_positive_int

DISCRETE_CONTACT_APPROXIMATIONS = ("sap", "tamsi", "similar", "lagged")
TICK_TARGET_MS = 0.4
RTF_TARGET = 1.5
PARTS = ("kinematics", "assembly", "solve")  # the controller's own work
# Columns of WholeBodyController.tick_timings: inputs, kinematics, assembly, solve, total.


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drake_handmpc.validation import positive_float_arg, positive_int_arg

    parser.add_argument("--out", default="out/bench_wbc", help="output folder")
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
                    contact_approximation: str | None = None) -> dict:
    """Simulates one shipped scenario and returns its timing record (library: no prints).

    Args:
        scenario_name: a shipped scenario (``scenario.list_scenarios``).
        duration_s: simulated time, in seconds.
        progress: show a tqdm bar.
        contact_approximation: the plant's discrete contact approximation ("sap",
            "tamsi", ...); None keeps the scenario's.

    The record holds the run's real-time factors (wall and CPU), fall verdict, QP
    counts, the in-loop tick timings (``tick``) and the raw arrays under ``_timings_s``
    and ``_states``.
    """
    from pydrake.systems.analysis import Simulator

    from drake_handmpc.falls import fell_from_log
    from drake_handmpc.scenario import load_scenario
    from drake_handmpc.simulation import build_diagram

    duration_s = require_positive("duration", duration_s)
    simulation = {"duration_s": duration_s}
    if contact_approximation is not None:
        simulation["plant_config"] = {"discrete_contact_approximation": contact_approximation}
    scenario = load_scenario(None, scenario_name, json.dumps({"simulation": simulation}))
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
    from drake_handmpc import humanoid
    from drake_handmpc.whole_body.controller import WholeBodyController

    plant = record["_plant"]
    states = record["_states"]
    states = states[np.all(np.isfinite(states), axis=1)]
    if states.shape[0] == 0:
        return _split_stats(np.zeros((0, 5)))
    controller = WholeBodyController(plant, record["_scenario"].whole_body, record["_q0"],
                                     humanoid.SOLE_CORNERS_IN_SOLE)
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


def plant_step_replay(record: dict, max_steps: int, window_s: float = 0.1) -> dict:
    """The plant's step alone: the scenario's plant (same config, ground, wall) driven
    open loop by the run's logged actuation (zero-order hold) from logged states.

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

    from drake_handmpc.station import add_scenario_plant

    times, states, actuations = record["_log_times"], record["_states"], record["_actuations"]
    rows = min(times.shape[0], states.shape[0], actuations.shape[0])
    times, states, actuations = times[:rows], states[:rows], actuations[:rows]
    dt = record["time_step_s"]
    steps_per_window = max(1, round(window_s / dt))
    # A run with a non-finite sample is not replayed: the actuation's zero-order hold
    # would carry it into the plant (a Drake assertion, not an exception).
    if rows == 0 or not (np.all(np.isfinite(states)) and np.all(np.isfinite(actuations))):
        return _stats_ms(np.zeros(0))
    usable = np.flatnonzero(times <= times[-1] - window_s)
    if len(usable) == 0:
        return _stats_ms(np.zeros(0))
    windows = max(1, min(len(usable), max_steps // steps_per_window))
    starts = usable[np.linspace(0, len(usable) - 1, windows).round().astype(int)]

    builder = DiagramBuilder()
    plant = add_scenario_plant(builder, record["_scenario"])[0]
    source = builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold(times, actuations.T)))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    samples = []
    for index in starts:
        context = diagram.CreateDefaultContext()
        context.SetTime(float(times[index]))
        plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(context),
                                        states[index])
        simulator = Simulator(diagram, context)
        simulator.Initialize()
        start = time.perf_counter()
        try:
            simulator.AdvanceTo(float(times[index]) + steps_per_window * dt)
        except RuntimeError:
            continue  # an open-loop window that the solver rejects is not timed
        samples.append(np.full(steps_per_window,
                               (time.perf_counter() - start) / steps_per_window))
    return _stats_ms(np.concatenate(samples) if samples else np.zeros(0))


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
    }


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
    axes[0].axvline(TICK_TARGET_MS, color="k", linestyle="--", label="target 0.4 ms")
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
    from drake_handmpc.errors import ConfigError
    from drake_handmpc.scenario import list_scenarios

    shipped = list_scenarios()
    unknown = [name for name in args.scenarios if name not in shipped]
    if unknown or len(set(args.scenarios)) != len(args.scenarios):
        raise ConfigError(f"--scenarios {args.scenarios!r} must name shipped scenarios, each "
                          f"once; known: {sorted(shipped)}")
    duration = require_positive("--duration", args.duration)
    replay = require_positive_int("--replay-ticks", args.replay_ticks)
    runs = require_positive_int("--runs", args.runs)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    groups, first_runs, all_runs = [], [], []
    for name in args.scenarios:
        seen = set()
        for approximation in _approximations(args.contact_approximations):
            records = [run_closed_loop(name, duration, contact_approximation=approximation)
                       for _ in range(runs)]
            actual = records[0]["discrete_contact_approximation"]
            if actual in seen:  # the scenario's own was also requested by name
                continue
            seen.add(actual)
            records[0]["replay"] = replay_ticks(records[0], replay)
            records[0]["plant_step"] = plant_step_replay(
                records[0], replay, window_s=min(0.1, duration / 2.0))
            groups.append(summarize_group(records))
            first_runs.append(records[0])
            all_runs += records
    _figure(groups, first_runs, out / "tick_times.png")

    def public(record):
        return {k: v for k, v in record.items() if not k.startswith("_")}

    def met(value):
        return value is not None and value <= TICK_TARGET_MS

    targets = {
        "tick_median_ms_max": TICK_TARGET_MS,
        "walk_in_place_rtf_min": RTF_TARGET,
        "note": "tick = whole controller update (inputs + compute + bookkeeping); "
                "compute = kinematics + assembly + solve; medians over runs; the wall "
                "real-time factor depends on the machine's load (load_average_1min)",
        "walk_in_place": {},
    }
    for group in groups:
        if group["scenario"] != "walk_in_place":
            continue
        targets["walk_in_place"][group["discrete_contact_approximation"]] = {
            "tick_total_median_met_in_loop": met(group["tick_median_ms"]["total"]),
            "tick_compute_median_met_in_loop": met(group["tick_median_ms"]["compute"]),
            "tick_total_median_met_replay": met(
                (group["replay"] or {}).get("total", {}).get("median_ms")),
            "rtf_met": bool((group["real_time_factor_median"] or 0.0) >= RTF_TARGET
                            and not group["fell_any"]),
            "cpu_rtf_met": bool((group["cpu_real_time_factor_median"] or 0.0) >= RTF_TARGET
                                and not group["fell_any"]),
        }
    results = {"groups": groups, "runs": [public(r) for r in all_runs], "targets": targets}
    (out / "results.json").write_text(json.dumps(results, indent=2))

    for group in groups:
        tick = group["tick_median_ms"]
        replay_total = (group["replay"] or {}).get("total", {}).get("median_ms")
        loads = ", ".join(f"{a:.1f}-{b:.1f}" for a, b in group["load_average_1min"])
        print(
            f"{group['scenario']} [{group['discrete_contact_approximation']}], "
            f"{group['runs']} runs: RTF median {group['real_time_factor_median']:.2f} "
            f"(CPU RTF {group['cpu_real_time_factor_median']:.2f}), fell={group['fell_any']}, "
            f"QP failures max {group['qp_failures_max']}, load {loads}"
        )
        parts = ", ".join(f"{part} {tick[part]:.3f}" for part in ("inputs",) + PARTS)
        print(f"  tick in loop: total median {tick['total']:.3f} ms (p90 "
              f"{group['tick_p90_ms']['total']:.3f}); compute {tick['compute']:.3f} ms "
              f"({parts} ms)" + ("" if replay_total is None
                                 else f"; replay total median {replay_total:.3f} ms"))
        budget = group["step_budget_ms"]
        plant_alone = (group["plant_step_standalone"] or {}).get("median_ms")
        if budget["rest_mean"] is not None:
            bound = 1.0 / (TICK_TARGET_MS + budget["rest_mean"])
            print(f"  per simulated ms: {budget['step_mean']:.3f} ms wall = tick "
                  f"{budget['tick_mean']:.3f} + rest {budget['rest_mean']:.3f} (plant step, "
                  f"other systems, logging); plant step alone "
                  + ("n/a" if plant_alone is None else f"{plant_alone:.3f}")
                  + f" ms; RTF at a {TICK_TARGET_MS} ms tick would be {bound:.2f}")
    for approximation, flags in targets["walk_in_place"].items():
        def word(flag):
            return "met" if flag else "NOT met"

        print(f"targets [{approximation}]: tick median <= {TICK_TARGET_MS} ms in loop "
              f"{word(flags['tick_total_median_met_in_loop'])} (compute "
              f"{word(flags['tick_compute_median_met_in_loop'])}, replay "
              f"{word(flags['tick_total_median_met_replay'])}); walk-in-place RTF >= "
              f"{RTF_TARGET} {word(flags['rtf_met'])} (CPU RTF {word(flags['cpu_rtf_met'])})")
    print(f"wrote {out / 'results.json'} and {out / 'tick_times.png'}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
