"""``drake-handmpc demo``: for now, the reduced-model walk recovering from a moderate push.

Walks in place on the LIPM plant under the Stage-1 MPC for 8 s and takes a
100 N, 0.1 s forward push at 2.7 s; writes the ``lipm-walk`` outputs into
``--out`` (default ``out/demo``) and prints the summary. The full humanoid
demo replaces this later.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"))


def run(args) -> int:
    from drake_handmpc.config import MpcConfig, PushConfig, RobotConfig
    from drake_handmpc.experiments.lipm_walk import run_lipm_walk, write_outputs

    push = PushConfig(force_n=100.0, start_s=2.7, duration_s=0.1, direction=[1.0, 0.0])
    result = run_lipm_walk(duration_s=8.0, push=push, progress=True)
    write_outputs(result, args.out, RobotConfig(), MpcConfig().support_polygon_scale,
                  name="demo")
    print(json.dumps(result["summary"], indent=2))
    print(f"wrote {args.out}/log.npz, demo.png, summary.json")
    return 1 if result["summary"]["fell"] else 0
