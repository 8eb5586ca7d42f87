"""The Stage-1 planner interface :class:`WalkingPlanner` and the one place a config picks one.

``WalkingMpcSystem`` receives a planner and calls only the methods declared
here. A planner is built from its configuration by :func:`make_walking_planner`,
which dispatches once on the configuration's type through the table
``_PLANNERS`` (a registry keyed by config type, like a typed union resolved in
one place): adding a planner is one new module (its config class and its
planner class) plus one entry in that table. Why a table and not a typed union
in the scenario: the scenario's ``mpc`` field stays one schema for the YAML
loader, and code that builds a planner by hand passes any registered config.
Every configuration carries ``period_s`` (s) and ``horizon_steps`` as
:class:`drake_handmpc.config.MpcConfig` does, so the gait schedule and the hand
planner read them the same way from any planner's configuration.

Every planner class takes ``(robot, gait, config, no_step_half_planes,
initial_footholds)`` and validates them in its constructor.
"""

from __future__ import annotations

import importlib
from typing import Protocol, runtime_checkable

from drake_handmpc.config import GaitConfig, MpcConfig, RobotConfig
from drake_handmpc.errors import ConfigError
from drake_handmpc.walking.gait import GaitSchedule
from drake_handmpc.walking.plan import Footholds, NoStepHalfPlane, WalkingPlan


@runtime_checkable
class WalkingPlanner(Protocol):
    """What ``WalkingMpcSystem`` needs of a Stage-1 planner.

    A planner is copied with ``copy.deepcopy`` once per system context (the copy
    owns its solver workspaces); the original is only read (gait clock, shifts).
    Run-time inputs reach :meth:`solve` already finite; a planner never returns
    NaN and marks a fallback plan ``failed``.
    """

    @property
    def schedule(self) -> GaitSchedule:
        """The gait clock the plans follow (which foot stands when; tick = ``period_s``)."""
        ...

    @property
    def horizon_steps(self) -> int:
        """N, the samples of every plan (the ``zmp_slack`` port is (N, 2))."""
        ...

    @property
    def period_s(self) -> float:
        """The replanning period T, seconds; plans start on multiples of it."""
        ...

    def initial_footholds(self) -> Footholds:
        """The feet at t = 0, world xy in metres."""
        ...

    def standing_plan(self, time_s: float, com_state, footholds: Footholds,
                      status: str = "standing") -> WalkingPlan:
        """A plan that holds still from ``com_state`` ((3, 2) rows position m,
        velocity m/s, acceleration m/s^2) at ``time_s`` (s, on the grid); the
        plan held before the first solve (``status="initial"``)."""
        ...

    def solve(self, time_s: float, com_state, footholds: Footholds, reach_delay_steps: int,
              velocity_command_xy=(0.0, 0.0),
              previous_plan: WalkingPlan | None = None) -> WalkingPlan:
        """Plans from the measured state at ``time_s`` (s, a multiple of ``period_s``).

        ``com_state``: (3, 2) CoM position (m), velocity (m/s), acceleration (m/s^2)
        in world xy. ``footholds``: the landed feet (m). ``reach_delay_steps``: N_D in
        [0, N): no ZMP slack before it. ``velocity_command_xy``: (2,) m/s. On a failed
        solve: ``previous_plan`` shifted (or a standing plan), marked ``failed``.
        """
        ...

    def shift_plan(self, plan: WalkingPlan, footholds: Footholds | None = None,
                   status: str = "shifted") -> WalkingPlan:
        """``plan`` one period later (the fallback of a tick whose inputs are not
        finite), marked ``failed``; ``footholds`` (m) are the feet at the new start."""
        ...


_PLANNERS: dict[str, str] = {
    "drake_handmpc.config:MpcConfig": "drake_handmpc.walking.lipm_mpc:WalkingMpc",
    "drake_handmpc.walking.support_hold:SupportHoldConfig":
        "drake_handmpc.walking.support_hold:SupportHoldPlanner",
}
"""One entry per planner: ``"module:ConfigClass"`` -> ``"module:PlannerClass"``.

Named by path, not imported, so the table costs no imports and a planner module
may hold its own config class without an import cycle."""


def _type_path(kind: type) -> str:
    return f"{kind.__module__}:{kind.__qualname__}"


def planner_class_for(config) -> type:
    """The planner class ``config``'s type selects (ConfigError for an unknown type)."""
    target = _PLANNERS.get(_type_path(type(config)))
    if target is None:
        known = ", ".join(sorted(path.split(":")[1] for path in _PLANNERS))
        raise ConfigError(f"mpc={config!r} is a {type(config).__name__}; no walking planner is "
                          f"registered for it (known: {known})")
    module_name, class_name = target.split(":")
    return getattr(importlib.import_module(module_name), class_name)


def make_walking_planner(
    config=None,
    robot: RobotConfig | None = None,
    gait: GaitConfig | None = None,
    no_step_half_planes: tuple[NoStepHalfPlane, ...] | list[NoStepHalfPlane] = (),
    initial_footholds: Footholds | None = None,
    body_half_planes: tuple[NoStepHalfPlane, ...] | list[NoStepHalfPlane] = (),
) -> WalkingPlanner:
    """The planner ``config`` selects (default ``MpcConfig()``: the LIPM MPC), built once.

    Args:
        config: a registered planner configuration (``MpcConfig``, ...).
        robot, gait: configuration (validated by the planner).
        no_step_half_planes: footstep centres p satisfy ``n . p >= d``.
        initial_footholds: the feet at t = 0 (m); default ``(0, +-w/2)``.
        body_half_planes: CoM keep-out half-planes ``n . c >= d`` (a wall the trunk
            must not touch); only planners that take them (the LIPM MPC) may get any.
    """
    config = MpcConfig() if config is None else config
    planner = planner_class_for(config)
    if body_half_planes:
        return planner(robot, gait, config, no_step_half_planes, initial_footholds,
                       body_half_planes=body_half_planes)
    return planner(robot, gait, config, no_step_half_planes, initial_footholds)
