"""Package discovery (the rest of the metadata is in pyproject.toml).

Every package under ``drake_handmpc/`` is found by setuptools; ``models/`` at the top of
the repository is mapped to ``drake_handmpc.models`` (``package-dir`` in pyproject.toml),
which discovery below the package folder cannot see, so it is the one name added here.
"""

from setuptools import find_packages, setup

setup(packages=find_packages(include=["drake_handmpc", "drake_handmpc.*"])
      + ["drake_handmpc.models"])
