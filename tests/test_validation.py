"""Validation: contiguous_index, the flag converters, and the API refusing bad input
(ConfigError naming the field)."""

import numpy as np
import pytest

from drake_handmpc.core.validation import contiguous_index


@pytest.mark.parametrize("index", [[3, 4, 5], [0], list(range(6, 37))])
def test_contiguous_runs_become_equivalent_slices(index):
    converted = contiguous_index(np.array(index))
    assert isinstance(converted, slice)
    data = np.random.default_rng(0).normal(size=(40, 2))
    np.testing.assert_array_equal(data[converted], data[np.array(index)])


@pytest.mark.parametrize("index", [[3, 5, 6], [5, 4, 3], [2, 2, 3], []])
def test_other_indices_stay_arrays(index):
    converted = contiguous_index(np.array(index, dtype=int))
    assert isinstance(converted, np.ndarray)
    np.testing.assert_array_equal(converted, index)


# ------------------------------------------------- the API refuses bad input, naming the field


def _wall_candidate(**fields):
    from drake_handmpc.environment.wall import CandidateConfig
    from drake_handmpc.scenarios.scenario import WallConfig

    return WallConfig(candidates=[CandidateConfig(name="c", **fields)])


def _crossed_mpc():
    from drake_handmpc.walking.lipm_mpc import WalkingMpc
    from drake_handmpc.walking.plan import Footholds

    return WalkingMpc(initial_footholds=Footholds(np.array([0.0, -0.1]), np.array([0.0, 0.1])))


def _narrow_mpc():
    from drake_handmpc.walking.lipm_mpc import WalkingMpc
    from drake_handmpc.walking.plan import Footholds

    return WalkingMpc(initial_footholds=Footholds(np.array([0.0, 0.04]), np.array([0.0, -0.04])))


def _candidates(*names):
    from drake_handmpc.core.contacts import ContactCandidate, rotation_from_normal

    rotation = rotation_from_normal((0.0, -1.0, 0.0))
    return [ContactCandidate((0.3 * i, 0.75, 1.1), rotation, 1.0, 300.0, name)
            for i, name in enumerate(names)]


def _validated(candidates, **options):
    from drake_handmpc.core.contacts import validated_candidates

    return validated_candidates(candidates, **options)


def _stacked(candidates):
    from drake_handmpc.core.contacts import stack_candidates

    return stack_candidates(candidates)


def _planner_system(candidates):
    from drake_handmpc.hand.planner_system import HandContactPlannerSystem

    return HandContactPlannerSystem(candidates)


def _load(tmp_path, text, name=None):
    from drake_handmpc.scenarios.scenario import load_scenario

    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    return load_scenario(path, name)


API_CASES = [
    # contact candidates: names
    ("duplicate-names", lambda tmp: _validated(_candidates("a", "b", "a")),
     r"candidates\[2\]\.name='a'"),
    ("duplicate-names-stacked", lambda tmp: _stacked(_candidates("a", "a")),
     r"candidates\[1\]\.name"),
    ("empty-name-where-names-identify", lambda tmp: _validated(_candidates("a", ""),
                                                               require_names=True),
     r"candidates\[1\]\.name=''"),
    ("blank-name", lambda tmp: _validated(_candidates(" a")), r"candidates\[0\]\.name=' a'"),
    ("empty-name-planner-system", lambda tmp: _planner_system(_candidates("")),
     r"candidates\[0\]\.name=''"),
    ("not-a-candidate", lambda tmp: _validated([*_candidates("a"), "b"]), r"candidates\[1\]"),
    # wall candidates: on their surface, normal toward the robot
    ("candidate-in-the-air", lambda tmp: _wall_candidate(position_m=[0.3, 0.0, 1.0]).validate(),
     r"wall\.candidates\[0\]\.position_m=.*'c'.*x_A"),
    ("candidate-inside-the-wall",
     lambda tmp: _wall_candidate(position_m=[-0.05, 0.0, 1.0]).validate(),
     r"wall\.candidates\[0\]\.position_m"),
    ("patch-candidate-floating",
     lambda tmp: _wall_candidate(position_m=[0.25, 0.0, 1.0], surface_mu=0.5).validate(),
     r"wall\.candidates\[0\]\.position_m=.*x_A"),
    ("candidate-off-the-edge", lambda tmp: _wall_candidate(position_m=[0.0, 1.6, 1.0]).validate(),
     r"wall\.candidates\[0\]\.position_m=.*y_A"),
    ("candidate-above-the-wall",
     lambda tmp: _wall_candidate(position_m=[0.0, 0.0, 2.5]).validate(),
     r"wall\.candidates\[0\]\.position_m"),
    ("normal-into-the-wall", lambda tmp: _wall_candidate(normal=[-1.0, 0.0, 0.0]).validate(),
     r"wall\.candidates\[0\]\.normal"),
    ("normal-along-the-wall", lambda tmp: _wall_candidate(normal=[0.0, 1.0, 0.0]).validate(),
     r"wall\.candidates\[0\]\.normal"),
    # walking MPC: the initial feet
    ("crossed-feet", lambda tmp: _crossed_mpc(), r"initial_footholds.*crossed"),
    ("feet-too-close", lambda tmp: _narrow_mpc(), r"initial_footholds.*min_step_width_m"),
    # scenario files
    ("missing-file", lambda tmp: _load_missing(tmp), r"missing\.yaml"),
    ("folder-as-file", lambda tmp: _load_folder(tmp), r"is a folder"),
    ("yaml-syntax", lambda tmp: _load(tmp, "a: [1,\nb: 2\n"), r"scenario\.yaml line \d"),
    ("yaml-wrong-type", lambda tmp: _load(tmp, "robot:\n  mass_kg: heavy\n"),
     r"scenario\.yaml line 2: robot\.mass_kg must be a number, got 'heavy'"),
    ("yaml-null", lambda tmp: _load(tmp, "gait: null\n"), r"gait must be a mapping"),
    ("yaml-unknown-child", lambda tmp: _load(tmp, "one: {task: stand}\n", "two"),
     r"'two' is not in"),
    # push windows
    ("push-after-the-run", lambda tmp: _push_window(1.7, 0.1, 0.5), r"--push-start 1\.7"),
    # probes of a first hour as a new user (raw tracebacks, hangs or silent acceptance)
    ("plan-contact-candidates-none", lambda tmp: _plan(None), r"candidates=None must be a list"),
    ("plan-contact-one-candidate", lambda tmp: _plan(_candidates("a")[0]),
     r"not one candidate \(write \[candidate\]\)"),
    ("candidate-name-none", lambda tmp: _candidate(name=None), r"name=None must be a string"),
    ("candidate-name-number", lambda tmp: _candidate(name=3), r"name=3 must be a string"),
    ("candidate-position-complex", lambda tmp: _candidate(position=(0.3 + 1j, 0.75, 1.1)),
     r"position=.*must hold real numbers, not complex"),
    ("mpc-horizon-huge", lambda tmp: _mpc(horizon_steps=1_000_000), r"horizon_steps=1000000"),
    ("push-force-huge", lambda tmp: _push(force_n=1e308), r"push\.force_n=1e\+308"),
    ("yaml-duplicate-key", lambda tmp: _load(tmp, "task: stand\ntask: walk\n"),
     r"scenario\.yaml line 2: duplicate key 'task' \(first at line 1\)"),
    ("yaml-python-tag", lambda tmp: _load(tmp, "robot: !!python/object:os.system {}\n"),
     r"scenario\.yaml line 1: tag '!!python/object:os\.system' is not allowed"),
    ("yaml-alias-loop", lambda tmp: _load(tmp, "walk_velocity_mps: &a [*a]\n"),
     r"refers to itself"),
    ("yaml-billion-laughs", lambda tmp: _load(tmp, _laughs()), r"expands to more than"),
    ("yaml-too-deep", lambda tmp: _load(tmp, "a: " + "[" * 100 + "]" * 100 + "\n"),
     r"nesting deeper than 64"),
    ("scenario-dev-zero", lambda tmp: _load_path("/dev/zero"), r"'/dev/zero' is not a regular"),
    ("scenario-fifo", lambda tmp: _load_fifo(tmp), r"fifo\.yaml' is not a regular file"),
    ("scenario-too-large", lambda tmp: _load(tmp, "#" * (1 << 20) + "\ntask: stand\n"),
     r"more than the 1048576"),
    ("start-off-the-ground", lambda tmp: _load(tmp, "initial_position_m: [1e308, 0]\n"),
     r"initial_position_m=\[1e\+308"),
    ("walk-velocity-unreachable", lambda tmp: _load(tmp, "walk_velocity_mps: [0.5, 0]\n"),
     r"walk_velocity_mps=\[0\.5, 0\.0\]: \|vx\| = 0\.5 m/s"),
    ("reach-force-over-the-limit",
     lambda tmp: _shipped("reach", "{hand: {reach: {force_n: 1e9}}}"),
     r"reach\.force_n=1000000000\.0 N is more than the candidate 'mid'"),
]


def _plan(candidates):
    from drake_handmpc.contact_planner import plan_contact

    return plan_contact(candidates, np.zeros((16, 2)), np.zeros((16, 3)), np.zeros((16, 2)),
                        mass=60.0, kappa=1e-4)


def _candidate(position=(0.3, 0.75, 1.1), name="c"):
    from drake_handmpc.core.contacts import ContactCandidate, rotation_from_normal

    return ContactCandidate(position, rotation_from_normal((0.0, -1.0, 0.0)), 1.0, 300.0, name)


def _mpc(**fields):
    from drake_handmpc.core.config import MpcConfig

    return MpcConfig(**fields).validate()


def _push(**fields):
    from drake_handmpc.core.config import PushConfig

    return PushConfig(**fields).validate()


def _laughs():
    """Ten lists of ten aliases of the previous: 10^10 values from about 400 bytes."""
    lines = ["l0: &l0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]" for i in range(1, 10)]
    return "\n".join(lines) + "\n"


def _load_path(path):
    from drake_handmpc.scenarios.scenario import load_scenario

    return load_scenario(path)


def _load_fifo(tmp_path):
    import os

    os.mkfifo(tmp_path / "fifo.yaml")
    return _load_path(tmp_path / "fifo.yaml")


def _shipped(name, overrides):
    from drake_handmpc.scenarios.scenario import load_scenario

    return load_scenario(None, name, overrides)


def _load_missing(tmp_path):
    from drake_handmpc.scenarios.scenario import load_scenario

    return load_scenario(tmp_path / "missing.yaml")


def _load_folder(tmp_path):
    from drake_handmpc.scenarios.scenario import load_scenario

    return load_scenario(tmp_path)


def _push_window(start, duration, run):
    from drake_handmpc.core.validation import check_push_window

    check_push_window(100.0, start, duration, run)


@pytest.mark.parametrize("call, field", [case[1:] for case in API_CASES],
                         ids=[case[0] for case in API_CASES])
def test_api_refuses_bad_input_naming_the_field(call, field, tmp_path):
    from drake_handmpc.core.errors import ConfigError

    with pytest.raises(ConfigError, match=field):
        call(tmp_path)


def test_the_checks_accept_what_is_valid(tmp_path):
    """The other side of the refusals: the shipped walls, unnamed candidates in the
    math API, a push inside its run, a writable folder."""
    from drake_handmpc.core.validation import check_push_window, require_output_dir
    from drake_handmpc.scenarios.scenario import list_scenarios, load_scenario

    for name in list_scenarios():
        assert load_scenario(scenario_name=name).name
    # A candidate on its own rotated patch may stand proud of the wall (the patch box
    # reaches back into it).
    _wall_candidate(position_m=[0.05, 0.0, 1.0], normal=[0.866, 0.5, 0.0]).validate()
    assert len(_stacked(_candidates("", ""))) == 2  # labels are optional for the math
    assert _candidate(name="").name == ""  # '' is an unnamed candidate (documented)
    check_push_window(100.0, 1.7, 0.1, 1.8)
    check_push_window(0.0, 5.0, 0.1, 1.0)  # no push: nothing to happen
    assert require_output_dir("--out", tmp_path / "new" / "sub") == tmp_path / "new" / "sub"
    assert not (tmp_path / "new").exists()  # checked, not created


@pytest.mark.parametrize("converter, text, ok", [
    ("positive_int_arg", "3", 3), ("positive_int_arg", "0", None),
    ("positive_int_arg", "1.5", None), ("nonnegative_int_arg", "0", 0),
    ("nonnegative_int_arg", "-1", None), ("positive_float_arg", "0.5", 0.5),
    ("positive_float_arg", "0", None), ("positive_float_arg", "inf", None),
    ("nonnegative_float_arg", "0", 0.0), ("nonnegative_float_arg", "-0.1", None),
    ("finite_float_arg", "-2", -2.0), ("finite_float_arg", "nan", None),
    ("seed_arg", "0", 0), ("seed_arg", "-1", None), ("seed_arg", str(2**32), None),
    ("unit_interval_arg", "0.99", 0.99), ("unit_interval_arg", "1", None),
])
def test_flag_converters(converter, text, ok):
    import argparse

    from drake_handmpc.core import validation

    function = getattr(validation, converter)
    if ok is None:
        with pytest.raises(argparse.ArgumentTypeError, match=repr(text)):
            function(text)
    else:
        assert function(text) == ok


def test_qp_compare_settings_refuse_a_seed_numpy_would_refuse_in_every_worker():
    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.experiments.qp_compare import SweepSettings

    with pytest.raises(ConfigError, match="seed=-1"):
        SweepSettings(outer_samples=1, seed=-1).validate()
    with pytest.raises(ValueError):  # what the workers would have hit
        np.random.default_rng([-1, 0])
