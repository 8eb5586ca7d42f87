"""The Stage-1 planner interface :class:`WalkingPlanner` and the one place a config picks one.

``WalkingMpcSystem`` receives a planner and calls only the methods declared
here. A planner is built from its configuration by :func:`make_walking_planner`,
which dispatches once on the configuration's kind through the table ``_PLANNERS``:
adding a planner is one new module (its config class, with a ``kind`` class attribute,
and its planner class) plus one entry in that table. A scenario names the kind in YAML
like a surface's (``mpc: {kind: support_hold, ...}``; without ``kind`` the mapping sets
fields of the scenario's current kind, ``lipm_mpc`` by default); :func:`load_stage1`
reads it and :func:`check_stage1_node` checks it before loading.

Every configuration carries ``period_s`` (s), ``horizon_steps`` and
``support_polygon_scale`` (the foot box the plan keeps its ZMP in, scaled about its
centre; 1: the real foot) as :class:`drake_handmpc.core.config.MpcConfig` does, so the gait
schedule, the hand planner and the drawings read them the same way from any planner's
configuration, and ``summary_keys()``, the planner's own keys in a run's summary.

Every planner class takes ``(robot, gait, config, no_step_half_planes,
initial_footholds, body_half_planes=())`` and validates them in its constructor. The
LIPM planners here share :class:`LipmPlannerBase` (the gait clock, the horizon, the feet
at t = 0, the shifted fallback and the CoM trajectory of a jerk sequence),
:func:`checked_initial_footholds` and :func:`com_state_array`.
"""

from __future__ import annotations

import importlib
from typing import Protocol, runtime_checkable

import numpy as np

from drake_handmpc.core.config import SIDES, GaitConfig, MpcConfig, RobotConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_finite_array
from drake_handmpc.walking.gait import GaitSchedule
from drake_handmpc.walking.plan import Footholds, NoStepHalfPlane, WalkingPlan, shifted_plan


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
              previous_plan: WalkingPlan | None = None,
              hand_out_of_reach: bool = False) -> WalkingPlan:
        """Plans from the measured state at ``time_s`` (s, a multiple of ``period_s``).

        ``com_state``: (3, 2) CoM position (m), velocity (m/s), acceleration (m/s^2)
        in world xy. ``footholds``: the landed feet (m). ``reach_delay_steps``: N_D in
        [0, N): no ZMP slack before it. ``velocity_command_xy``: (2,) m/s. On a failed
        solve: ``previous_plan`` shifted (or a standing plan), marked ``failed``.
        ``hand_out_of_reach``: the hand planner's out-of-reach latch is set (no candidate
        has been within the arm's reach for a while; a planner may plan differently then,
        one with a single polygon ignores it).
        """
        ...

    def shift_plan(self, plan: WalkingPlan, footholds: Footholds | None = None,
                   status: str = "shifted") -> WalkingPlan:
        """``plan`` one period later (the fallback of a tick whose inputs are not
        finite), marked ``failed``; ``footholds`` (m) are the feet at the new start."""
        ...


class LipmPlannerBase:
    """What the LIPM planners of this package share (a :class:`WalkingPlanner` needs
    the first five; the trajectory is how both turn a CoM jerk into a plan).

    A subclass sets ``_schedule`` (its :class:`GaitSchedule`), ``_N`` and ``_T`` (the
    horizon and the period, s), ``_height`` (CoM height, m), ``_pred`` (the
    ``lipm.prediction_matrices`` of that horizon) and ``_initial_footholds``.
    """

    @property
    def schedule(self) -> GaitSchedule:
        """The gait clock this planner plans with (immutable)."""
        return self._schedule

    @property
    def horizon_steps(self) -> int:
        return self._N

    @property
    def period_s(self) -> float:
        return self._T

    def initial_footholds(self) -> Footholds:
        """The feet at t = 0 (m)."""
        return Footholds(self._initial_footholds.left_xy.copy(),
                         self._initial_footholds.right_xy.copy())

    def shift_plan(self, plan: WalkingPlan, footholds: Footholds | None = None,
                   status: str = "shifted") -> WalkingPlan:
        """``plan`` one MPC step later: first sample dropped, extended with zero jerk.

        The fallback of a failed solve; the result is marked ``failed`` and
        carries ``status``. Footsteps that have landed by the new start are
        dropped; stance, phase and footholds follow the gait clock (``footholds``
        defaults to the plan's own).

        Args:
            plan: the plan to shift (must come from a planner with the same period).
            footholds: the feet at the new start time, m.
            status: text stored in the result.
        """
        return shifted_plan(plan, self._schedule, footholds, status)

    def _com_trajectory(self, x0: np.ndarray, jerk: np.ndarray):
        """(position (N, 3), velocity (N, 3), acceleration (N, 3), zmp (N, 2), initial
        (3, 3)) of the CoM from ``x0`` ((3, 2) rows position, velocity, acceleration)
        under ``jerk`` ((N, 2), m/s^3); z holds the CoM height, zero rates."""
        N, pred = self._N, self._pred
        position, velocity = np.zeros((N, 3)), np.zeros((N, 3))
        acceleration, zmp = np.zeros((N, 3)), np.zeros((N, 2))
        for axis in range(2):
            state, u = x0[:, axis], jerk[:, axis]
            position[:, axis] = pred.position_state @ state + pred.position_jerk @ u
            velocity[:, axis] = pred.velocity_state @ state + pred.velocity_jerk @ u
            acceleration[:, axis] = pred.acceleration_state @ state + pred.acceleration_jerk @ u
            zmp[:, axis] = pred.zmp_state @ state + pred.zmp_jerk @ u
        position[:, 2] = self._height
        initial = np.zeros((3, 3))
        initial[:, :2] = x0
        initial[0, 2] = self._height
        return position, velocity, acceleration, zmp, initial


def checked_initial_footholds(gait: GaitConfig, initial_footholds: Footholds | None,
                              half_planes, min_step_width_m: float | None = None
                              ) -> Footholds:
    """The feet at t = 0 (default ``(0, +-w/2)``, w the nominal step width), finite,
    at least ``min_step_width_m`` apart laterally (left on the +y side; None: no such
    check) and on the allowed side of every validated ``(normal, offset)`` half-plane.

    Raises:
        ConfigError: naming the offending field and quoting its value.
    """
    if initial_footholds is None:
        half_width = 0.5 * gait.nominal_step_width_m
        initial_footholds = Footholds(
            left_xy=np.array([0.0, half_width]), right_xy=np.array([0.0, -half_width])
        )
    footholds = Footholds(
        left_xy=require_finite_array("initial_footholds.left_xy",
                                     initial_footholds.left_xy, (2,)).copy(),
        right_xy=require_finite_array("initial_footholds.right_xy",
                                      initial_footholds.right_xy, (2,)).copy(),
    )
    width = float(footholds.left_xy[1] - footholds.right_xy[1])
    if min_step_width_m is not None and width < min_step_width_m - 1e-9:
        raise ConfigError(
            f"initial_footholds: left_xy={footholds.left_xy.tolist()!r} and "
            f"right_xy={footholds.right_xy.tolist()!r} are "
            + ("crossed (the left foot must be on the +y side of the right one)"
               if width <= 0.0 else "too close")
            + f": lateral distance {width:.4g} m < gait.min_step_width_m="
            f"{min_step_width_m!r}")
    for index, (normal, offset) in enumerate(half_planes):
        for side in SIDES:
            p = footholds.of(side)
            if float(normal @ p) < offset - 1e-9:
                raise ConfigError(
                    f"initial_footholds.{side}_xy={p!r} violates "
                    f"no_step_half_planes[{index}] (n . p = {float(normal @ p)!r} < "
                    f"d = {offset!r})"
                )
    return footholds


def com_state_array(com_state) -> np.ndarray:
    """(3, 2) rows position, velocity, acceleration; a (2, 2) input gets zero acceleration."""
    array = require_finite_array("com_state", com_state)
    if array.shape == (2, 2):
        array = np.vstack([array, np.zeros((1, 2))])
    if array.shape != (3, 2):
        raise ConfigError(
            f"com_state has shape {array.shape}, expected (3, 2) or (2, 2) "
            "(rows position, velocity[, acceleration]; columns x, y)"
        )
    return array.copy()


_PLANNERS: dict[str, tuple[str, str]] = {
    "lipm_mpc": ("drake_handmpc.core.config:MpcConfig",
                 "drake_handmpc.walking.lipm_mpc:WalkingMpc"),
    "support_hold": ("drake_handmpc.walking.support_hold:SupportHoldConfig",
                     "drake_handmpc.walking.support_hold:SupportHoldPlanner"),
}
"""One entry per planner: its kind -> (``"module:ConfigClass"``, ``"module:PlannerClass"``).

Named by path, not imported, so the table costs no imports and a planner module
may hold its own config class without an import cycle."""


def _load(path: str) -> type:
    module_name, class_name = path.split(":")
    return getattr(importlib.import_module(module_name), class_name)


def stage1_kinds() -> tuple[str, ...]:
    """The registered Stage-1 kinds, in table order."""
    return tuple(_PLANNERS)


def stage1_config_class(kind, where: str = "mpc.kind") -> type:
    """The config dataclass of ``kind``; ConfigError listing the known kinds."""
    from drake_handmpc.core.yaml_check import resolve_string_annotations

    if kind not in _PLANNERS:
        raise ConfigError(f"{where}={kind!r} is not a Stage-1 kind; known: {list(_PLANNERS)}")
    cls = _load(_PLANNERS[kind][0])
    resolve_string_annotations(cls)  # the typed loader and the YAML check read the types
    return cls


def stage1_kind(config) -> str:
    """The kind of a Stage-1 configuration object (ConfigError for an unregistered type)."""
    path = f"{type(config).__module__}:{type(config).__qualname__}"
    for kind, (config_path, _) in _PLANNERS.items():
        if config_path == path:
            return kind
    raise ConfigError(f"mpc={config!r} is a {type(config).__name__}; no walking planner is "
                      f"registered for it (known: {list(_PLANNERS)})")


def planner_class_for(config) -> type:
    """The planner class ``config``'s kind selects (ConfigError for an unknown type)."""
    return _load(_PLANNERS[stage1_kind(config)][1])


def load_stage1(mapping, current=None, where: str = "mpc"):
    """The Stage-1 config a YAML mapping gives (plain values, as ``yaml_load`` reads
    them): with ``kind`` that kind's defaults and the fields; without, the fields set
    on ``current`` (a copy; default ``MpcConfig()``). Raises ConfigError naming
    ``where``."""
    import copy

    from pydrake.common.yaml import yaml_dump, yaml_load_typed

    current = MpcConfig() if current is None else current
    if not isinstance(mapping, dict):
        raise ConfigError(f"{where}={mapping!r} must be a mapping of Stage-1 fields")
    fields = {key: value for key, value in mapping.items() if key != "kind"}
    kind = mapping.get("kind", stage1_kind(current))
    cls = stage1_config_class(kind, f"{where}.kind")
    base = copy.deepcopy(current) if type(current) is cls else cls()
    try:
        return yaml_load_typed(schema=cls, data=yaml_dump(fields), defaults=base)
    except (RuntimeError, KeyError, TypeError, ValueError, AssertionError) as error:
        raise ConfigError(f"{where} ({kind}): cannot load: {type(error).__name__}: "
                          f"{error}") from None


def stage1_yaml(config) -> dict:
    """``{"kind": ..., fields}`` of a Stage-1 config: what :func:`load_stage1` reads back."""
    from pydrake.common.yaml import yaml_dump_typed, yaml_load

    return {"kind": stage1_kind(config), **yaml_load(data=yaml_dump_typed(config))}


def check_stage1_node(node, path: str, where: str, check_node) -> None:
    """Raises ConfigError unless the YAML ``node`` is a mapping of Stage-1 fields: those
    of its ``kind`` when it names one, else fields some registered kind has (the loader
    then checks them against the scenario's kind)."""
    import yaml

    def at(item) -> str:
        return where if where.startswith("--") else f"{where} line {item.start_mark.line + 1}"

    if not isinstance(node, yaml.MappingNode):
        raise ConfigError(f"{at(node)}: {path} must be a mapping of Stage-1 fields such as "
                          "{kind: lipm_mpc, terminal: none}")
    kinds = [value for key, value in node.value if key.value == "kind"]
    fields = yaml.MappingNode(node.tag, [(k, v) for k, v in node.value if k.value != "kind"])
    fields.start_mark = node.start_mark
    if kinds:
        check_node(fields, stage1_config_class(kinds[0].value, f"{at(node)}: {path}.kind"),
                   path, where)
        return
    errors = []
    for kind in _PLANNERS:
        try:
            check_node(fields, stage1_config_class(kind), path, where)
            return
        except ConfigError as error:
            errors.append(str(error))
    raise ConfigError(errors[0])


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
            must not touch); each planner says what it does with them.
    """
    config = MpcConfig() if config is None else config
    planner = planner_class_for(config)
    return planner(robot, gait, config, no_step_half_planes, initial_footholds,
                   body_half_planes=body_half_planes)
