"""The code stays ruff-clean (the rules are in pyproject.toml), so style drift fails CI."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_ruff_check_passes():
    ruff = shutil.which("ruff")
    if ruff is None:
        pytest.skip("ruff not installed: pip install -e '.[test]'")
    result = subprocess.run(
        [ruff, "check", "drake_handmpc", "tests", "examples", "models"],
        cwd=ROOT, capture_output=True, text=True, check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_cli_lists_every_registered_command():
    # Every registered subcommand's module imports and builds its parser.
    from drake_handmpc.cli import COMMANDS, build_parser

    for name in COMMANDS:
        build_parser(name)  # imports the module and adds its arguments
    help_text = subprocess.run(
        [sys.executable, "-m", "drake_handmpc.cli", "--help"], cwd=ROOT,
        capture_output=True, text=True, check=True,
    ).stdout
    for name in COMMANDS:
        assert name in help_text
