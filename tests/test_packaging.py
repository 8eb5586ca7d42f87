"""What a wheel of this tree holds and needs: every subpackage and data file ships, and every
module the package imports at its top level comes from a core dependency.

The end-to-end check (a wheel in a fresh venv without extras running the demo and
``plan_contact``) is ``.ci/clean_install``, which ``.ci/run`` runs after the tests.
"""

from __future__ import annotations

import ast
import importlib.metadata
import re
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Imports that only an extra provides, and the modules allowed to make them (each inside a
# function, with an error naming the extra when it is missing).
EXTRA_IMPORTS = {
    "gurobipy": ("gurobi", {"drake_handmpc/contact_planner/gurobi.py",
                            "drake_handmpc/experiments/bench_miqp.py"}),
    "ray": ("cluster", {"drake_handmpc/sweeps/executors.py"}),
    "pinocchio": ("pinocchio", {"drake_handmpc/whole_body/pinocchio_kinematics.py"}),
}


@pytest.fixture(scope="module")
def distribution():
    """The setuptools Distribution of this tree, configured but not built."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from distutils.core import run_setup

        return run_setup(str(ROOT / "setup.py"), stop_after="config")


def _package_folders() -> dict[str, Path]:
    """Every folder of the source tree that holds Python files, by its package name."""
    folders = {"drake_handmpc.models": ROOT / "models"}
    for init in (ROOT / "drake_handmpc").rglob("*.py"):
        folder = init.parent
        if "__pycache__" in folder.parts:
            continue
        name = ".".join(folder.relative_to(ROOT).parts)
        folders[name] = folder
    return folders


def test_every_package_folder_ships(distribution):
    folders = _package_folders()
    assert sorted(distribution.packages) == sorted(folders)
    for name, folder in folders.items():
        assert (folder / "__init__.py").is_file(), f"{name} has no __init__.py"


def test_every_data_file_ships(distribution):
    import fnmatch

    for name, folder in _package_folders().items():
        patterns = distribution.package_data.get(name, [])
        for path in folder.iterdir():
            if path.is_file() and path.suffix not in (".py", ".pyc"):
                assert any(fnmatch.fnmatch(path.name, p) for p in patterns), (
                    f"{path.relative_to(ROOT)} is not in package data {name}: {patterns}")


def _third_party_imports() -> dict[str, set[str]]:
    """Top-level module name -> the package files that import it (absolute imports only)."""
    stdlib = set(sys.stdlib_module_names)
    found: dict[str, set[str]] = {}
    files = [*(ROOT / "drake_handmpc").rglob("*.py"), *(ROOT / "models").glob("*.py")]
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in stdlib and top not in ("drake_handmpc", "__future__"):
                    found.setdefault(top, set()).add(str(path.relative_to(ROOT)))
    return found


def _requirement_name(requirement: str) -> str:
    return re.split(r"[<>=!~\[; ]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def _top_level_modules(distribution_name: str) -> set[str]:
    """The top-level modules an installed distribution provides (from its file list)."""
    found = importlib.metadata.distribution(distribution_name)
    top_level = (found.read_text("top_level.txt") or "").split()
    return {*top_level, *(Path(str(f)).parts[0].split(".")[0] for f in found.files or []
                          if not str(f).startswith(".."))}


def test_every_import_is_a_core_dependency(distribution):
    core = sorted({_requirement_name(r) for r in distribution.install_requires})
    provided = {name: _top_level_modules(name) for name in core}
    for module, files in sorted(_third_party_imports().items()):
        if module in EXTRA_IMPORTS:
            extra, allowed = EXTRA_IMPORTS[module]
            assert files <= allowed, f"{module} (extra {extra!r}) imported by {files - allowed}"
            assert extra in distribution.extras_require
            continue
        assert any(module in modules for modules in provided.values()), (
            f"{module} (imported by {sorted(files)}) comes from no core dependency {core}")
