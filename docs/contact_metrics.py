"""Prints the README's hand-contact table: the demo and the robustness cases, one run each.

Run from the repository root (about 4 CPU-minutes, two cases at a time)::

    python docs/contact_metrics.py                 # prints a markdown table
    python docs/contact_metrics.py --json out.json # and writes the numbers

Cases: the demo, the demo without the hand, a low-friction patch next to a grippy one,
candidates on surfaces rotated by +-30 degrees, and the wrist sensor with 2, 5 and 10 N of
noise per axis plus a bias (``drake_handmpc.running.closed_loop.robustness_scenario``).
"""

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

CASES = (("demo", None), ("demo, no hand", None), ("low-friction patch", "low_friction"),
         ("+-30 deg surfaces", "rotated"), ("sensor noise 2 N", 2.0),
         ("sensor noise 5 N", 5.0), ("sensor noise 10 N", 10.0))
KEYS = ("fell", "fall_time_s", "contact_time_s", "contact_onsets", "contact_episodes",
        "max_hand_normal_force_n", "max_planned_hand_normal_force_n", "hand_force_rms_error_n",
        "slip_fraction", "max_slack_before_contact_m")


def _summary(case) -> dict:
    from drake_handmpc.running.closed_loop import robustness_scenario, run_closed_loop
    from drake_handmpc.scenarios.scenario import load_scenario

    label, what = case
    if label == "demo":
        scenario = load_scenario(scenario_name="default")
    elif label == "demo, no hand":
        scenario = load_scenario(scenario_name="default", scenario_text="{hand_enabled: false}")
    elif isinstance(what, float):
        scenario = robustness_scenario("sensor_noise", noise_std_n=what)
    else:
        scenario = robustness_scenario(what)
    summary = run_closed_loop(scenario)["summary"]
    return {key: summary.get(key) for key in KEYS}


def _cell(value, digits=1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", default=None, help="also write the numbers to this file")
    args = parser.parse_args()
    with ProcessPoolExecutor(2) as pool:
        rows = dict(zip([label for label, _ in CASES], pool.map(_summary, CASES), strict=True))
    print("| case | fell | touches / planned contacts | peak true / planned normal force, N "
          "| RMS normal-force error, N | slip, % of contact samples |")
    print("|---|---|---|---|---|---|")
    for label, row in rows.items():
        fell = f"at {row['fall_time_s']:.2f} s" if row["fell"] else "no"
        slip = None if row["slip_fraction"] is None else 100.0 * row["slip_fraction"]
        print(f"| {label} | {fell} | {row['contact_onsets']} / {row['contact_episodes']} "
              f"| {_cell(row['max_hand_normal_force_n'])} / "
              f"{_cell(row['max_planned_hand_normal_force_n'])} "
              f"| {_cell(row['hand_force_rms_error_n'])} | {_cell(slip)} |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as stream:
            json.dump(rows, stream, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
