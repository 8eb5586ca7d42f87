"""``WalkingMpcSystem``, kept importable from its old home (it lives in ``walking.system``)."""

from drake_handmpc.walking.system import WalkingMpcSystem

__all__ = ["WalkingMpcSystem"]
