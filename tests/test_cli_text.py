"""What the command line says: every command takes --no-progress, a flag error points to the
subcommand's own help, the top-level help is plain text, lipm-push prints a short list like
demo, and a shape error reads in words."""

from __future__ import annotations

import numpy as np
import pytest

from drake_handmpc import ConfigError, cli


@pytest.mark.parametrize("command", sorted(cli.COMMANDS))
def test_every_command_accepts_no_progress(command):
    args, extras = cli.build_parser(command).parse_known_args([command, "--no-progress"])
    assert extras == [] and args.no_progress is True


def test_an_unknown_flag_points_to_the_subcommands_help(capsys):
    assert cli.main(["lipm-push", "--no-such-flag"]) == 2
    error = capsys.readouterr().err.strip()
    assert error == ("drake-handmpc lipm-push: error: unrecognized arguments: --no-such-flag "
                     "(see drake-handmpc lipm-push --help)")


def test_the_top_level_help_is_plain_text(capsys):
    assert cli.main(["--help"]) == 0
    text = capsys.readouterr().out
    assert "``" not in text and ":mod:" not in text and "drake-handmpc COMMAND --help" in text


def test_lipm_push_prints_a_short_list_like_demo(tmp_path, capsys):
    out = tmp_path / "lipm_push"
    assert cli.main(["lipm-push", "--duration", "0.5", "--push-force", "0", "--no-progress",
                     "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "{" not in printed  # not the JSON document
    assert "  fell: False" in printed and "  fall_reason: None" in printed
    assert "  max_hand_normal_force_n: None" in printed


def test_a_shape_error_says_the_shape_in_words():
    from drake_handmpc.core.validation import require_finite_array

    with pytest.raises(ConfigError) as error:
        require_finite_array("delta_zmp", np.zeros(3), (None, 2))
    assert str(error.value) == ("delta_zmp has shape (3,), expected rows of 2 numbers "
                                "(any number of rows)")


@pytest.mark.skipif(__import__("importlib").util.find_spec("gurobipy") is not None,
                    reason="gurobipy is installed")
@pytest.mark.parametrize("argv", [
    ["lipm-push", "--method", "gurobi"],
    ["demo", "--set", "{contact_planner: {method: gurobi}}"],
])
def test_the_gurobi_back_end_without_gurobipy_is_refused_naming_it(argv, tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main([*argv, "--out", str(out)]) == 2
    error = capsys.readouterr().err.strip()
    assert "gurobipy" in error and "method='gurobi'" in error and "\n" not in error
    assert not out.exists()
