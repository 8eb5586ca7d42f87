"""Regenerates the README's demo pictures under docs/ from a demo run.

Run from the repository root::

    python docs/make_figures.py                   # runs the demo
    python docs/make_figures.py --demo out/demo   # reuses a finished demo folder

It runs ``drake-handmpc demo`` into ``out/docs/demo`` (unless ``--demo DIR`` points at a
finished one), then writes small PNGs: ``demo_frame.png`` (the video frame at 2.7 s,
rendered by Drake) and ``fig5.png``. The push sweeps' Fig.-4 pictures are the sweeps' own
``push_sweep.png``, kept beside their ``results.json`` under ``docs/results/``.
"""

import argparse
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent


def _shrink(source: Path, target: Path, width_px: int) -> None:
    from PIL import Image

    image = Image.open(source).convert("RGB")
    height_px = round(image.size[1] * width_px / image.size[0])
    image.resize((width_px, height_px), Image.LANCZOS).quantize(colors=128).save(
        target, optimize=True)
    print(f"wrote {target} ({target.stat().st_size // 1024} KB)")


def _run(*argv: str) -> None:
    subprocess.run([sys.executable, "-m", "drake_handmpc.cli", *argv], check=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demo", type=Path, default=None, help="a finished demo folder")
    args = parser.parse_args()

    demo = args.demo
    if demo is None:
        demo = Path("out/docs/demo")
        _run("demo", "--no-animation", "--no-progress", "--out", str(demo))

    from drake_handmpc.experiments.demo import DEFAULT_FPS, make_scenario
    from drake_handmpc.rendering.render import write_video
    from drake_handmpc.running.run_log import SimulationLog

    frames = Path("out/docs/frame")
    write_video(SimulationLog.load_npz(demo / "log.npz"), make_scenario(), frames,
                fps=DEFAULT_FPS, frame_png=2.7)
    (DOCS / "demo_frame.png").write_bytes((frames / "demo_frame.png").read_bytes())
    print(f"wrote {DOCS / 'demo_frame.png'}")
    _shrink(demo / "fig5.png", DOCS / "fig5.png", 640)
    return 0


if __name__ == "__main__":
    sys.exit(main())
