"""Re-names the first failures a committed humanoid sweep called ``controller_qp_failure``
under the classifier's time order, by re-running those runs.

``classify_limit`` once named a whole-body QP failure first whenever it came at or before
the fall, whatever its time; it now takes its place among the physical limits by its
time (``drake_handmpc.running.push_limits``). A sweep's ``results.json`` keeps each
bracket's reason but not the signals it was judged on, so this script re-runs the
smallest failing run of every bracket named ``controller_qp_failure``
(``sweeps.push.simulate_push`` on the cell's case and force), checks that the re-run is
the committed one (it fails the same bracket and the earlier rule names it
``controller_qp_failure`` too), and writes the current rule's reason into the file, with
the per-distance counts recomputed. A run that does not reproduce keeps its reason and is
listed. Run from the repository root (it simulates; about 5-10 s a run)::

    python docs/reclassify_limits.py docs/results/humanoid_default [...]   # rewrites them
    python docs/reclassify_limits.py --dry-run docs/results/humanoid_*     # prints only

With ``--from-signals`` the script re-runs nothing: it reads the failing runs' signals
from the sweep folder's own ``results.jsonl`` (the runner's per-case records, which keep
them) and classifies those, which is exact (``classify_limit`` is a pure function of the
signals). Each rewritten ``results.json`` records what was done under ``reclassified``.
"""

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

SIDES = {"with_hand": True, "without_hand": False, "without_hand_paper": False}
BRACKETS = (("limit_reason", "first_failure_force_n", "within_limits"),
            ("fall_limit_reason", "first_fall_force_n", "survived"))
QP = "controller_qp_failure"


def _case(settings: dict, cell: dict, side: str):
    from drake_handmpc.sweeps.push import make_push_case

    polygon = {"with_hand": settings["hand_polygon"], "without_hand": "real",
               "without_hand_paper": "conservative"}[side]
    return make_push_case(
        plant=settings["plant"], recovery_steps=cell["recovery_steps"],
        gait_phase=cell["gait_phase"], push_direction_xy=cell["push_direction_xy"],
        push_duration_s=settings["push_duration_s"], hand_enabled=SIDES[side],
        seed=settings["seed"], force_min_n=settings["force_min_n"],
        force_max_n=settings["force_max_n"], force_tol_n=settings["force_tol_n"],
        mu=settings["mu"], foot_clearance_m=settings["foot_clearance_m"],
        stage1=settings["stage1"], stage1_polygon=polygon,
        overrides=settings.get("overrides", "{}"),
        monotonic_grid_points=settings["monotonic_grid_points"])


def _earlier_rule_names_qp(signals: dict) -> bool:
    """Whether the classifier before the time order named the run's first failure a QP
    failure: any failed QP tick at or before the fall (or one without a time)."""
    if signals.get("controller_failures", 0) <= 0:
        return False
    time_s, fall = signals.get("controller_failure_time_s"), signals.get("fall_time_s")
    return time_s is None or not signals["fell"] or fall is None or time_s <= fall + 1e-9


def _rerun(job):
    from drake_handmpc.running.push_limits import classify_limit
    from drake_handmpc.sweeps.push import simulate_push

    settings, cell, side, force, bracket = job
    run = simulate_push(_case(settings, cell, side), force)
    signals = run["signals"]
    failed = (not run["within_limits"]) if bracket == "within_limits" else run["fell"]
    limit = classify_limit(signals)
    return {"reproduced": bool(failed and _earlier_rule_names_qp(signals)),
            "reason": limit["reason"], "events": limit["events"]}


def _from_signals(records_path: Path, document: dict, jobs: dict) -> dict:
    """The classification of each bracket's smallest failing run from the signals the
    sweep's ``results.jsonl`` kept for it (the same keys as the re-runs')."""
    from drake_handmpc.running.push_limits import classify_limit

    runs = {}
    for line in records_path.read_text(encoding="utf-8").splitlines():
        record = json.loads(line)
        case = record["case"]
        side = ("with_hand" if case["hand_enabled"] else
                "without_hand" if case["stage1_polygon"] == "real" else "without_hand_paper")
        runs[(case["recovery_steps"], case["gait_phase"], side)] = record["result"]
    results = {}
    for (index, side, key), job in jobs.items():
        cell = document["cells"][index]
        bracket = job[4]
        at_failure = runs[(cell["recovery_steps"], cell["gait_phase"], side)][bracket][
            "at_failure"]
        limit = classify_limit(at_failure["signals"])
        results[(index, side, key)] = {
            "reproduced": at_failure["force_n"] == job[3] and _earlier_rule_names_qp(
                at_failure["signals"]),
            "reason": limit["reason"], "events": limit["events"]}
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--dry-run", action="store_true", help="print, write nothing")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--from-signals", action="store_true",
                        help="classify the signals the folder's results.jsonl kept; no re-run")
    args = parser.parse_args()
    from drake_handmpc.sweeps.push_tables import per_distance_rows

    for folder in args.folders:
        path = folder / "results.json"
        document = json.loads(path.read_text(encoding="utf-8"))
        if document["settings"]["plant"] != "humanoid":
            print(f"{path}: not a humanoid sweep (the reduced model has no whole-body QP)",
                  file=sys.stderr)
            return 2
        # One re-run per bracket, keyed by (cell index, side, reason key): the two
        # brackets' smallest failing runs are often the same run, each judged by its own.
        jobs = {}
        for index, cell in enumerate(document["cells"]):
            for side in SIDES:
                record = cell.get(side)
                if not record:
                    continue
                for key, force_key, bracket in BRACKETS:
                    if record.get(key) == QP and record.get(force_key) is not None:
                        jobs[(index, side, key)] = (document["settings"], cell, side,
                                                    record[force_key], bracket)
        if args.from_signals:
            results = _from_signals(folder / "results.jsonl", document, jobs)
        else:
            with ProcessPoolExecutor(max_workers=args.workers) as pool:
                results = dict(zip(jobs, pool.map(_rerun, jobs.values()), strict=True))
        renamed, kept = {}, []
        for (index, side, key), job in jobs.items():
            cell = document["cells"][index]
            result = results[(index, side, key)]
            label = (f"{cell['recovery_steps']} steps, phase {cell['gait_phase']:g}, {side}, "
                     f"{key}, {job[3]:g} N")
            if not result["reproduced"]:
                kept.append(label)
                print(f"{folder.name}: {label}: not reproduced, kept", file=sys.stderr)
                continue
            first = ", ".join(f"{e['reason']} {e['time_s']}" for e in result["events"][:3])
            print(f"{folder.name}: {label}: {result['reason']} ({first})")
            if result["reason"] != QP:
                renamed[label] = result["reason"]
            cell[side][key] = result["reason"]
        if args.dry_run:
            continue
        document["per_distance"] = per_distance_rows(document["cells"])
        document["reclassified"] = {
            "by": "python docs/reclassify_limits.py" + (
                " --from-signals" if args.from_signals else ""),
            "rule": "controller_qp_failure ordered by time among the physical limits",
            "reruns": 0 if args.from_signals else len(jobs), "brackets": len(jobs),
            "renamed": renamed,
            "not_reproduced_kept": kept}
        path.write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")
        print(f"{path}: {len(jobs)} brackets, {len(renamed)} renamed, {len(kept)} kept",
              file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
