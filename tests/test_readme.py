"""Every ```python block of the README runs as written, so the library snippets stay true.

Fails when a block raises (an import moved, a signature changed, an assert in the
snippet no longer holds) or when the README loses its python blocks altogether.
"""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
_BLOCK = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)


def _python_blocks() -> list[str]:
    return _BLOCK.findall(README.read_text())


def test_the_readme_has_python_snippets():
    assert len(_python_blocks()) >= 1


@pytest.mark.parametrize("index", range(len(_python_blocks())))
def test_readme_python_block_runs(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a snippet that writes files writes them here
    source = _python_blocks()[index]
    exec(compile(source, f"README.md python block {index}", "exec"), {"__name__": "__readme__"})


def test_the_module_map_names_every_module_of_the_package():
    """Fails when a module or subpackage is added, moved or renamed without the README's
    module map following (and when the map names one that no longer exists)."""
    package = README.parent / "drake_handmpc"
    text = README.read_text()
    start = text.index("## Module map")
    section = text[start:text.index("\n## ", start + 1)]
    names = {path.name for path in package.iterdir()
             if (path.suffix == ".py" and path.name != "__init__.py")
             or (path.is_dir() and (path / "__init__.py").exists())}
    missing = sorted(name for name in names if f"`{name}" not in section
                     and f"`{name.removesuffix('.py')}/" not in section)
    assert not missing, f"modules missing from the README's module map: {missing}"
    existing = {path.name for path in package.rglob("*.py")}
    named = set(re.findall(r"`([a-z_]+\.py)", section))
    stale = sorted(named - existing - {"make_humanoid.py"})  # the model script lives in models/
    assert not stale, f"the module map names modules that do not exist: {stale}"


def test_the_reproduction_script_runs_every_committed_sweep_with_its_flags(tmp_path):
    """examples/reproduce_paper.sh, run with a stand-in ``drake-handmpc`` that records its
    arguments, runs one push-sweep per folder of docs/results/ and no other, each with the
    Stage-1 and controller YAML, hand polygon, force range, gait phases and baselines its
    results.json records."""
    import json
    import os
    import shutil
    import subprocess
    import sys

    from drake_handmpc.experiments.push_sweep import DEFAULT_PHASES

    if shutil.which("bash") is None:
        pytest.skip("no bash")
    fake = tmp_path / "bin" / "drake-handmpc"
    fake.parent.mkdir()
    fake.write_text(f"#!{sys.executable}\nimport json, sys\nprint(json.dumps(sys.argv[1:]))\n")
    fake.chmod(0o755)
    env = dict(os.environ, PATH=f"{fake.parent}{os.pathsep}{os.environ['PATH']}",
               OUT=str(tmp_path / "out"), SWEEP_ARGS="")
    script = README.parent / "examples" / "reproduce_paper.sh"
    printed = subprocess.run(["bash", str(script)], env=env, check=True, capture_output=True,
                             text=True).stdout.splitlines()
    sweeps = {}
    for argv in map(json.loads, printed):
        if argv[0] != "push-sweep":
            continue
        flags, key = {}, None
        for word in argv[1:]:
            if word.startswith("--"):
                key = word
                flags[key] = []
            else:
                assert key is not None, argv
                flags[key].append(word)
        flags = {k: values[0] if len(values) == 1 else values for k, values in flags.items()}
        sweeps[Path(flags["--out"]).name.removeprefix("fig4_")] = flags
    for path in sorted((README.parent / "docs" / "results").glob("*/results.json")):
        settings = json.loads(path.read_text())["settings"]
        flags = sweeps.pop(path.parent.name, None)
        assert flags is not None, f"the script does not run {path.parent.name}"
        assert flags["--plant"] == settings["plant"], path
        assert flags.get("--stage1", "{}") == settings["stage1"], path
        assert flags.get("--set", "{}") == settings.get("overrides", "{}"), path
        assert flags.get("--hand-polygon", "conservative") == settings["hand_polygon"], path
        assert float(flags["--force-max"]) == settings["force_max_n"], path
        assert float(flags["--force-tol"]) == settings["force_tol_n"], path
        cells = json.loads(path.read_text())["cells"]
        phases = ([float(p) for p in flags["--phases"]] if "--phases" in flags
                  else list(DEFAULT_PHASES))
        assert sorted({c["gait_phase"] for c in cells}) == phases, path
        baselines = ("both" if any(c["without_hand_paper"] for c in cells) else
                     "strongest" if any(c["without_hand"] for c in cells) else "none")
        assert flags.get("--baselines", "both") == baselines, path
    assert not sweeps, f"the script runs sweeps with no committed results: {sorted(sweeps)}"
