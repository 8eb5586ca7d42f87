"""Prints the README's push-sweep table from the committed sweeps' results.json files.

Run from the repository root (reads only; no simulation)::

    python docs/push_results.py                      # every docs/results/*/results.json
    python docs/push_results.py path/to/results.json # or the files named
    python docs/push_results.py --figures            # also redraw each push_sweep.png

One row per plant and Stage-1 mode: the mean max impulse over the gait phases at the
0 / 1 / 2-step walls, recovered within the contact's limits without and with the hand, the
gain, the survived-at-all bracket beside it and what failed first in the smallest failing
run of each cell (``drake_handmpc.running.push_limits``); each row's command below the table.
Each ``docs/results/<plant>_<mode>/`` folder holds one ``push-sweep`` run's
``results.json`` (``--out docs/results/<plant>_<mode>``, then keep only results.json and
push_sweep.png). A sweep run without baselines (``--baselines none``) takes the
no-hand cases of the default sweep of its plant, cell by cell, in the table and, with
``--figures``, in its redrawn picture (the title says so).
"""

import argparse
import json
import sys
from pathlib import Path

from drake_handmpc.sweeps.push_readme import readme_table, with_default_baselines

ROOT = Path(__file__).resolve().parent / "results"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("paths", nargs="*", type=Path,
                        help=f"results.json files (default: {ROOT.name}/*/results.json)")
    parser.add_argument("--figures", action="store_true",
                        help="redraw each file's push_sweep.png beside it")
    args = parser.parse_args()
    paths = args.paths or sorted(ROOT.glob("*/results.json"))
    if not paths:
        print(f"no results.json under {ROOT}", file=sys.stderr)
        return 2
    documents = []
    for path in paths:
        document = json.loads(Path(path).read_text(encoding="utf-8"))
        if document.get("command") != "push-sweep":
            print(f"{path}: not a push-sweep results.json", file=sys.stderr)
            return 2
        documents.append(document)
    print(readme_table(documents), end="")
    if args.figures:
        from drake_handmpc.experiments.push_sweep import plot_push_sweep

        merged = with_default_baselines(documents)
        for path, (document, borrowed) in zip(paths, merged, strict=True):
            note = " (no-hand: the default's)" if borrowed else ""
            plot_push_sweep(document, Path(path).parent / "push_sweep.png", note)
            print(f"wrote {Path(path).parent / 'push_sweep.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
