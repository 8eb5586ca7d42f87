"""The public surface: top-level names, lazy loading, --version, Drake types in ContactCandidate."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import drake_handmpc as dh
from drake_handmpc.core.contacts import ContactCandidate, rotation_from_normal
from drake_handmpc.core.errors import ConfigError


def test_every_public_name_resolves_to_its_defining_module():
    import importlib

    for name in dh.__all__:
        value = getattr(dh, name)
        if name.startswith("__"):
            continue
        module = dh._LAZY.get(name)
        if module is not None:
            defining = importlib.import_module(f"drake_handmpc.{module}")
            assert getattr(defining, name) is value, name
    assert dh.plan_contact is importlib.import_module("drake_handmpc.contact_planner").plan_contact
    with pytest.raises(AttributeError, match="no_such_name"):
        dh.no_such_name  # noqa: B018


def test_import_is_lazy_and_plan_contact_is_reachable():
    """A fresh interpreter: importing the package loads neither pydrake nor the planner;
    the first touch of ``dh.plan_contact`` does."""
    code = ("import sys; import drake_handmpc as dh; "
            "print('pydrake' in sys.modules, 'drake_handmpc.contact_planner' in sys.modules); "
            "f = dh.plan_contact; "
            "print('drake_handmpc.contact_planner' in sys.modules, callable(f))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False", "True", "True"]


def test_version_flag_prints_the_package_version():
    done = subprocess.run([sys.executable, "-m", "drake_handmpc.cli", "--version"],
                          capture_output=True, text=True)
    assert done.returncode == 0
    assert done.stdout.strip() == f"drake-handmpc {dh.__version__}"


def test_contact_candidate_accepts_a_rotation_matrix_and_a_pose():
    from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

    R = RotationMatrix(RollPitchYaw(0.3, -0.2, 1.1))
    p = np.array([0.4, -0.6, 1.05])
    from_drake = ContactCandidate(p, R, 0.7, 250.0, "drake")
    from_array = ContactCandidate(p, R.matrix(), 0.7, 250.0, "array")
    np.testing.assert_array_equal(from_drake.rotation, R.matrix())
    from_pose = ContactCandidate.from_pose(RigidTransform(R, p), 0.7, 250.0, "pose")
    np.testing.assert_array_equal(from_pose.position, p)
    np.testing.assert_array_equal(from_pose.rotation, R.matrix())
    # The same cone: identical violations for forces in and out of it.
    rng = np.random.default_rng(3)
    for force in rng.normal(scale=100.0, size=(20, 3)):
        np.testing.assert_array_equal(from_drake.cone_violation(force),
                                      from_array.cone_violation(force))
    # The pose round-trips through RigidTransform; its z axis is the normal.
    X = from_array.pose
    np.testing.assert_allclose(X.translation(), p, atol=0.0)
    np.testing.assert_allclose(X.rotation().matrix()[:, 2], from_array.normal, atol=1e-15)
    with pytest.raises(ConfigError, match="X_WS"):
        ContactCandidate.from_pose(np.eye(4), 0.7, 250.0)


def test_a_drake_rotation_still_has_to_be_a_rotation():
    """A reflection wrapped so it looks like a RotationMatrix is refused (det = -1)."""

    class Wrapped:
        def __init__(self, matrix):
            self._matrix = matrix

        def matrix(self):
            return self._matrix

    reflection = rotation_from_normal((1.0, 0.0, 0.0)) @ np.diag([1.0, 1.0, -1.0])
    with pytest.raises(ConfigError, match="rotation"):
        ContactCandidate((0.0, 0.0, 1.0), Wrapped(reflection), 0.5, 100.0)
