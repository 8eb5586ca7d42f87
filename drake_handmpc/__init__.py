"""drake_handmpc: a walking MPC with planned hand contacts, on Drake.

Implements and extends Mason, Rotella, Schaal and Righetti, "An MPC Walking
Framework With External Contact Forces", ICRA 2018.

The names a user builds with are importable from the top level::

    import drake_handmpc as dh

    wall = dh.wall_candidates(0.6, heights=[1.0], lateral=[0.0, 0.3], mu=0.8,
                              max_normal_force=300.0)   # hand-contact candidates
    plan = dh.plan_contact(wall, ...)                    # the contact MIQP
    mpc = dh.WalkingMpcSystem.from_config(...)           # the Stage-1 MPC, a LeafSystem

They are loaded on first use (importing the package does not import pydrake), so
``import drake_handmpc`` stays fast; ``__all__`` lists them all.
"""

from __future__ import annotations

import importlib

from drake_handmpc.core.errors import ConfigError as ConfigError
from drake_handmpc.core.errors import HandMpcError as HandMpcError

__version__ = "0.1.0"

_LAZY: dict[str, str] = {}
"""Public name -> the module (under drake_handmpc) that defines it."""
for _module, _names in {
    "core.config": ("RobotConfig", "GaitConfig", "MpcConfig", "PushConfig"),
    "core.contacts": ("ContactCandidate", "rotation_from_normal", "wall_candidates",
                 "friction_pyramid"),
    "contact_force": ("solve_contact_force", "Qp1ContactForce", "ContactForceResult",
                      "solve_qp2_force_space"),
    "contact_planner": ("plan_contact", "ContactPlannerConfig", "ContactPlan"),
    "walking.lipm_mpc": ("WalkingMpc",),
    "walking.plan": ("WalkingPlan", "Footstep", "FootstepPlan", "Footholds", "NoStepHalfPlane"),
    "walking.gait": ("GaitSchedule",),
    "walking.planner": ("WalkingPlanner", "make_walking_planner"),
    "core.lipm": ("zmp_lipm", "zmp_hand", "delta_zmp"),
    "walking.system": ("WalkingMpcSystem",),
    "hand.command": ("HandMode", "HandCommand"),
    "hand.planner_system": ("HandContactPlannerSystem",),
    "hand.command_vectors": ("HandCommandVectors",),
    "stations.lipm_plant": ("LipmPlant",),
    "hand.reduced_hand": ("ReducedHand",),
    "hand.force_sensor": ("HandForceSensor",),
    "whole_body.controller": ("WholeBodyController",),
    "whole_body.config": ("WholeBodyControllerConfig",),
    "stations.humanoid": ("add_humanoid", "nominal_positions"),
    "environment": ("Environment", "BoxConfig", "PanelConfig", "NoStepLineConfig", "Surface",
                    "register_surface", "place_wall"),
    "environment.wall": ("WallConfig", "CandidateConfig"),
    "scenarios.scenario": ("Scenario", "load_scenario", "list_scenarios"),
    "running.simulation": ("build_diagram", "populate_diagram", "simulate"),
    "running.run_log": ("SimulationLog",),
    "stations.station": ("add_scenario_plant", "make_station"),
    "running.closed_loop": ("run_closed_loop",),
    "stations.falls": ("stop_at_fall", "FallStop", "FALL_STOP_MARGIN_S"),
    "running.reduced_loop": ("lipm_push_scenario", "default_push", "add_lipm_walk"),
    "rendering.render": ("DemoRenderer", "write_video"),
}.items():
    for _name in _names:
        _LAZY[_name] = _module
del _module, _names, _name

__all__ = sorted(["ConfigError", "HandMpcError", "__version__", *_LAZY])


def __getattr__(name: str):
    """Imports the defining module of a public name on first access (PEP 562)."""
    module_name = _LAZY.get(name)
    if module_name is None:
        raise AttributeError(f"module 'drake_handmpc' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"drake_handmpc.{module_name}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
