"""Scenarios: typed configuration loaded from YAML, the diagram builder and the simulator.

A :class:`Scenario` composes one dataclass per concern (robot, gait, MPC, push, whole-body
controller, wall with its contact candidates, reach command, simulation). Load it in
layers with :func:`load_scenario` (a YAML file, a named child in it, an inline override),
which validates after loading (``yaml_load_typed`` accepts NaN and negative numbers).
The shipped scenarios live in ``drake_handmpc/scenarios/*.yaml``; :func:`list_scenarios`
names them.

:func:`build_diagram` wires a MultibodyPlant (ground, wall, humanoid), the push, the wrist
force sensor, the whole-body controller and, for walking, the Stage-1 MPC;
:func:`simulate` runs it and returns a :class:`SimulationLog` of numpy arrays. No
visualizer is ever added.

Frames: world W (z up, ground at z = 0). The wall frame A has its origin on the
robot-facing surface at ground level, +x_A the outward normal (toward the robot), +z_A
up; the wall box occupies -thickness <= x_A <= 0, |y_A| <= width / 2, 0 <= z_A <= height.
``WallConfig.position_m`` (x, y in W) and ``yaw_rad`` place A in W.
"""

# No `from __future__ import annotations`: yaml_load_typed reads the dataclass field types
# at run time and cannot evaluate string annotations.
import dataclasses
import math
import typing
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from drake_handmpc.config import GaitConfig, MpcConfig, PushConfig, RobotConfig
from drake_handmpc.contact_planner import ContactPlannerConfig
from drake_handmpc.errors import ConfigError
from drake_handmpc.validation import (
    require_finite_array,
    require_finite_scalar,
    require_nonnegative,
    require_positive,
)
from drake_handmpc.whole_body.config import WholeBodyControllerConfig

TASKS = ("stand", "walk", "reach", "demo")
"""What a scenario does: stand still, walk with the Stage-1 MPC, reach a wall candidate
and hold a force, or the full closed loop (built in :mod:`drake_handmpc.closed_loop`)."""
CONTACT_MODELS = ("point", "hydroelastic_with_fallback")
DISCRETE_CONTACT_APPROXIMATIONS = ("sap", "tamsi", "similar", "lagged")


def _resolve_string_annotations(cls) -> None:
    """Turns string field annotations of a dataclass tree into real types, in place.

    ``yaml_load_typed`` reads ``dataclasses.fields(cls)[i].type`` directly; a module with
    ``from __future__ import annotations`` leaves those as strings, which the loader
    cannot use. Idempotent.
    """
    hints = typing.get_type_hints(cls)
    for item in dataclasses.fields(cls):
        if isinstance(item.type, str):
            item.type = hints[item.name]
        if dataclasses.is_dataclass(item.type):
            _resolve_string_annotations(item.type)


for _schema in (RobotConfig, GaitConfig, MpcConfig, PushConfig, WholeBodyControllerConfig,
                ContactPlannerConfig):
    _resolve_string_annotations(_schema)


def _vector(name: str, value, size: int) -> np.ndarray:
    return require_finite_array(name, value, (size,))


@dataclass
class CandidateConfig:
    """One hand-contact candidate on the wall, given in the wall frame A."""

    name: str = "candidate"
    # Contact point in the wall frame A, in meters; x_A = 0 lies on the surface.
    position_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    # Outward surface normal in A (toward the robot), any non-zero length; [1, 0, 0] is the
    # wall's own normal, a tilted one models a rotated surface patch.
    normal: list[float] = field(default_factory=lambda: [1.0, 0.0, 0.0])
    # Friction coefficient the planner assumes, dimensionless (paper: 1).
    mu: float = 1.0
    # Simulated friction of the candidate's own surface patch against the hand,
    # dimensionless (the combined coefficient); 0 keeps the wall's surface. A candidate
    # with a rotated normal or a non-zero surface_mu gets a box patch (see _add_wall).
    surface_mu: float = 0.0
    # Largest normal force the planner may ask for, in newtons.
    max_normal_force_n: float = 200.0

    def validate(self, prefix: str = "candidate") -> "CandidateConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        if not self.name:
            raise ConfigError(f"{prefix}.name={self.name!r} must be a non-empty string")
        _vector(f"{prefix}.position_m", self.position_m, 3)
        normal = _vector(f"{prefix}.normal", self.normal, 3)
        if np.linalg.norm(normal) < 1e-9:
            raise ConfigError(f"{prefix}.normal={self.normal!r} must be a non-zero vector")
        require_positive(f"{prefix}.mu", self.mu)
        require_nonnegative(f"{prefix}.surface_mu", self.surface_mu)
        require_positive(f"{prefix}.max_normal_force_n", self.max_normal_force_n)
        return self


CANDIDATE_SURFACE_TOLERANCE_M = 0.01
"""A wall candidate's x_A (its distance from the wall surface) may be at most this, m."""
MIN_CANDIDATE_NORMAL_COSINE = 0.1
"""A candidate's normal must make less than ~84 deg with the wall's outward normal."""


@dataclass
class WallConfig:
    """A vertical box welded to the world, and the contact candidates on it."""

    enabled: bool = True
    # Origin of the wall frame A (robot-facing surface, ground level) in W: x, y in meters.
    position_m: list[float] = field(default_factory=lambda: [0.0, -0.65])
    # Rotation of A about world z, in radians. pi/2 makes the wall face +y (robot at +y).
    yaw_rad: float = math.pi / 2
    # Box size: thickness (along x_A), width (along y_A), height, in meters.
    size_m: list[float] = field(default_factory=lambda: [0.1, 3.0, 2.0])
    # Coulomb friction of the wall surface in the simulation, dimensionless.
    friction_mu: float = 1.0
    # Footstep centres keep at least this distance from the wall surface, in meters
    # (paper: 0.35).
    foot_clearance_m: float = 0.35
    candidates: list[CandidateConfig] = field(default_factory=list)

    def validate(self, prefix: str = "wall") -> "WallConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        _vector(f"{prefix}.position_m", self.position_m, 2)
        require_finite_scalar(f"{prefix}.yaw_rad", self.yaw_rad)
        size = _vector(f"{prefix}.size_m", self.size_m, 3)
        if np.any(size <= 0.0):
            raise ConfigError(f"{prefix}.size_m={self.size_m!r} must be > 0 in every axis")
        require_positive(f"{prefix}.friction_mu", self.friction_mu)
        require_nonnegative(f"{prefix}.foot_clearance_m", self.foot_clearance_m)
        names = set()
        for index, candidate in enumerate(self.candidates):
            candidate.validate(f"{prefix}.candidates[{index}]")
            if candidate.name in names:
                raise ConfigError(
                    f"{prefix}.candidates[{index}].name={candidate.name!r} is not unique"
                )
            names.add(candidate.name)
            if candidate.surface_mu > 0.0 and not candidate.surface_mu < 2.0 * self.friction_mu:
                raise ConfigError(
                    f"{prefix}.candidates[{index}].surface_mu={candidate.surface_mu!r} must be "
                    f"< 2 x {prefix}.friction_mu={self.friction_mu!r} (the hand carries the "
                    "wall's friction; a patch cannot make the combined coefficient larger)")
            p_A = np.asarray(candidate.position_m, dtype=float)
            where = f"{prefix}.candidates[{index}]"
            named = f"(candidate {candidate.name!r})"
            if not 0.0 < p_A[2] <= size[2]:
                raise ConfigError(
                    f"{where}.position_m={candidate.position_m!r} {named}: "
                    f"height must lie in (0, {size[2]}] m (on the wall)"
                )
            # A candidate with its own patch may stand proud of the wall as long as the
            # patch box (its outer face through the point) still reaches back into it.
            normal = np.asarray(candidate.normal, dtype=float)
            proud = (PATCH_SIZE_M[0] * normal[0] / np.linalg.norm(normal)
                     - CANDIDATE_SURFACE_TOLERANCE_M
                     if candidate_needs_patch(self, candidate) else CANDIDATE_SURFACE_TOLERANCE_M)
            if not -CANDIDATE_SURFACE_TOLERANCE_M <= p_A[0] <= max(proud,
                                                                   CANDIDATE_SURFACE_TOLERANCE_M):
                raise ConfigError(
                    f"{where}.position_m={candidate.position_m!r} {named}: x_A={p_A[0]!r} m "
                    f"must lie in [-{CANDIDATE_SURFACE_TOLERANCE_M}, "
                    f"{max(proud, CANDIDATE_SURFACE_TOLERANCE_M):.3g}] m "
                    "of the wall surface x_A = 0 (off the surface: a point in the air or "
                    "inside the wall)"
                )
            if abs(p_A[1]) > 0.5 * size[1]:
                raise ConfigError(
                    f"{where}.position_m={candidate.position_m!r} {named}: y_A={p_A[1]!r} m "
                    f"must lie within the wall's width, |y_A| <= {0.5 * size[1]!r} m (off the edge)"
                )
            if normal[0] < MIN_CANDIDATE_NORMAL_COSINE * np.linalg.norm(normal):
                raise ConfigError(
                    f"{where}.normal={candidate.normal!r} {named} must point out of the wall, "
                    f"toward the robot: its x_A component must be > "
                    f"{MIN_CANDIDATE_NORMAL_COSINE} of its length (it points into the wall or "
                    "along it)"
                )
        return self

    def rotation_WA(self) -> np.ndarray:
        """R_WA (3, 3) of the wall frame."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def origin_W(self) -> np.ndarray:
        """p_WA (3,) in meters: the wall frame origin in world."""
        return np.array([self.position_m[0], self.position_m[1], 0.0], dtype=float)

    def candidate_position_W(self, candidate: CandidateConfig) -> np.ndarray:
        """p_WC (3,) in meters of a candidate."""
        return self.origin_W() + self.rotation_WA() @ np.asarray(candidate.position_m, float)

    def candidate_normal_W(self, candidate: CandidateConfig) -> np.ndarray:
        """Unit outward normal (3,) of a candidate in world."""
        normal = self.rotation_WA() @ np.asarray(candidate.normal, dtype=float)
        return normal / np.linalg.norm(normal)

    def contact_candidates(self) -> list:
        """The candidates as :class:`drake_handmpc.contacts.ContactCandidate` in world."""
        from drake_handmpc.contacts import ContactCandidate

        return [
            ContactCandidate.from_normal(
                self.candidate_position_W(c), self.candidate_normal_W(c), c.mu,
                c.max_normal_force_n, c.name,
            )
            for c in self.candidates
        ]

    def find_candidate(self, name: str) -> CandidateConfig:
        """The candidate called ``name``; raises ConfigError listing the known names."""
        for candidate in self.candidates:
            if candidate.name == name:
                return candidate
        raise ConfigError(
            f"candidate {name!r} is not on the wall; known: {[c.name for c in self.candidates]}"
        )


@dataclass
class ReachConfig:
    """The ``reach`` task: move the controller's hand to one candidate and hold a force."""

    # Name of the wall candidate to reach (empty: the first one).
    candidate: str = ""
    # Time the reach starts, in seconds.
    start_s: float = 0.5
    # Duration of the hand's approach to the point, in seconds.
    approach_s: float = 1.0
    # How far past the surface (along -normal) the position target lies, in meters, so the
    # hand presses on the wall rather than hovering at it (the demo's reach uses it too,
    # with contact_threshold_n).
    press_depth_m: float = 0.01
    # Commanded normal force once in contact, in newtons (force ON the robot along n).
    force_n: float = 30.0
    # Ramp of the commanded force from 0 to force_n after contact, in seconds.
    force_ramp_s: float = 0.2
    # Measured normal force that declares contact, in newtons.
    contact_threshold_n: float = 2.0
    # Time in contact before the hand releases (0: never), in seconds.
    hold_s: float = 2.0
    # Demo task: contact stays reported this long after the wrist sensor last saw it, in
    # seconds, so a bounce does not send Algorithm 1 back to REACHING (0: no hysteresis).
    contact_hold_s: float = 0.0

    def validate(self, prefix: str = "reach") -> "ReachConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        require_nonnegative(f"{prefix}.start_s", self.start_s)
        require_positive(f"{prefix}.approach_s", self.approach_s)
        require_nonnegative(f"{prefix}.press_depth_m", self.press_depth_m)
        require_nonnegative(f"{prefix}.force_n", self.force_n)
        require_nonnegative(f"{prefix}.force_ramp_s", self.force_ramp_s)
        require_positive(f"{prefix}.contact_threshold_n", self.contact_threshold_n)
        require_nonnegative(f"{prefix}.hold_s", self.hold_s)
        require_nonnegative(f"{prefix}.contact_hold_s", self.contact_hold_s)
        return self


@dataclass
class SimulationConfig:
    """Plant, contact model, duration, seed and the wrist force sensor's error model."""

    # Plant (and controller log) time step, in seconds.
    time_step_s: float = 0.001
    # "point" or "hydroelastic_with_fallback".
    contact_model: str = "point"
    # Discrete solver: "sap" (implicit joint damping, robust), "tamsi", "similar", "lagged".
    discrete_contact_approximation: str = "sap"
    # Simulated duration, in seconds.
    duration_s: float = 2.0
    # Seed of every random draw (sensor noise), an integer.
    random_seed: int = 0
    # Coulomb friction of the ground, dimensionless.
    ground_friction_mu: float = 1.0
    # Period of the logged signals, in seconds (the plant runs at time_step_s).
    log_period_s: float = 0.01
    # Wrist force sensor: white Gaussian noise standard deviation per axis, in newtons,
    # and a constant bias (3,) in world, in newtons.
    hand_force_noise_std_n: float = 0.0
    hand_force_bias_n: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def validate(self, prefix: str = "simulation") -> "SimulationConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        require_positive(f"{prefix}.time_step_s", self.time_step_s)
        if self.time_step_s > 0.01:
            raise ConfigError(f"{prefix}.time_step_s={self.time_step_s!r} must be <= 0.01 s")
        if self.contact_model not in CONTACT_MODELS:
            raise ConfigError(
                f"{prefix}.contact_model={self.contact_model!r} must be one of {CONTACT_MODELS}"
            )
        if self.discrete_contact_approximation not in DISCRETE_CONTACT_APPROXIMATIONS:
            raise ConfigError(
                f"{prefix}.discrete_contact_approximation="
                f"{self.discrete_contact_approximation!r} must be one of "
                f"{DISCRETE_CONTACT_APPROXIMATIONS}"
            )
        require_positive(f"{prefix}.duration_s", self.duration_s)
        if isinstance(self.random_seed, bool) or not isinstance(self.random_seed, int) or not (
            0 <= self.random_seed < 2**32
        ):
            raise ConfigError(
                f"{prefix}.random_seed={self.random_seed!r} must be an integer in [0, 2^32)"
            )
        require_positive(f"{prefix}.ground_friction_mu", self.ground_friction_mu)
        require_positive(f"{prefix}.log_period_s", self.log_period_s)
        if self.log_period_s < self.time_step_s:
            raise ConfigError(
                f"{prefix}.log_period_s={self.log_period_s!r} must be >= time_step_s="
                f"{self.time_step_s!r}"
            )
        require_nonnegative(f"{prefix}.hand_force_noise_std_n", self.hand_force_noise_std_n)
        _vector(f"{prefix}.hand_force_bias_n", self.hand_force_bias_n, 3)
        return self


@dataclass
class Scenario:
    """Everything one run needs; see the module docstring for the frames."""

    name: str = "unnamed"
    # One of TASKS.
    task: str = "stand"
    # Commanded CoM velocity (x, y) in world for walking, in m/s (zero: walk in place).
    walk_velocity_mps: list[float] = field(default_factory=lambda: [0.0, 0.0])
    # Start pose of the robot: midpoint of the soles (x, y) in meters, heading in radians.
    initial_position_m: list[float] = field(default_factory=lambda: [0.0, 0.0])
    initial_yaw_rad: float = 0.0
    # False disables the hand contact planner (the demo's --no-hand): stepping alone.
    hand_enabled: bool = True
    robot: RobotConfig = field(default_factory=RobotConfig)
    gait: GaitConfig = field(default_factory=GaitConfig)
    mpc: MpcConfig = field(default_factory=MpcConfig)
    push: PushConfig = field(default_factory=PushConfig)
    whole_body: WholeBodyControllerConfig = field(default_factory=WholeBodyControllerConfig)
    # Stage 2, the hand contact planner; the humanoid's reach from the shoulder point to a
    # wall contact is 0.60 m (shoulder to palm 0.56 m plus the 0.04 m hand radius).
    contact_planner: ContactPlannerConfig = field(
        default_factory=lambda: ContactPlannerConfig(arm_length=0.6))
    wall: WallConfig = field(default_factory=WallConfig)
    reach: ReachConfig = field(default_factory=ReachConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)

    def validate(self) -> "Scenario":
        """Raises ConfigError naming the first invalid field (dotted path); returns self."""
        if not self.name:
            raise ConfigError(f"name={self.name!r} must be a non-empty string")
        if self.task not in TASKS:
            raise ConfigError(f"task={self.task!r} must be one of {TASKS}")
        _vector("walk_velocity_mps", self.walk_velocity_mps, 2)
        _vector("initial_position_m", self.initial_position_m, 2)
        require_finite_scalar("initial_yaw_rad", self.initial_yaw_rad)
        self.robot.validate("robot")
        self.gait.validate("gait")
        self.mpc.validate("mpc")
        self.push.validate("push")
        self.whole_body.validate()
        self.contact_planner.validate()
        self.wall.validate("wall")
        self.reach.validate("reach")
        self.simulation.validate("simulation")
        if self.task == "reach":
            if not self.wall.enabled or not self.wall.candidates:
                raise ConfigError(
                    "task='reach' needs wall.enabled=True and at least one wall.candidates entry"
                )
            if self.reach.candidate:
                self.wall.find_candidate(self.reach.candidate)
        if not math.isclose(
            self.whole_body.control_period_s, self.simulation.time_step_s, rel_tol=1e-9
        ) and self.whole_body.control_period_s < self.simulation.time_step_s:
            raise ConfigError(
                f"whole_body.control_period_s={self.whole_body.control_period_s!r} must be >= "
                f"simulation.time_step_s={self.simulation.time_step_s!r}"
            )
        return self

    def reach_candidate(self) -> CandidateConfig:
        """The candidate the reach task targets (the first one if none is named)."""
        if self.reach.candidate:
            return self.wall.find_candidate(self.reach.candidate)
        if not self.wall.candidates:
            raise ConfigError("wall.candidates is empty: nothing to reach")
        return self.wall.candidates[0]


# ---------------------------------------------------------------------------------------
# Loading and the registry of shipped scenarios.


def scenario_directory() -> Path:
    """The folder of the shipped scenario YAML files."""
    return Path(str(resources.files("drake_handmpc.scenarios")))


def list_scenarios() -> dict[str, Path]:
    """Every shipped scenario: name -> YAML file. Each file holds one top-level key per
    scenario; the file ``stand.yaml`` holds the scenario ``stand``, and so on."""
    from pydrake.common.yaml import yaml_load

    registry: dict[str, Path] = {}
    for path in sorted(scenario_directory().glob("*.yaml")):
        for name in yaml_load(filename=str(path)):
            if name in registry:
                raise ConfigError(f"scenario {name!r} is defined in {registry[name]} and {path}")
            registry[name] = path
    return registry


_YAML_TAG = "tag:yaml.org,2002:"


def _node_kind(node) -> str:
    """What a YAML node holds, in words, for an error message."""
    import yaml

    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    if isinstance(node, yaml.SequenceNode):
        return "a list"
    if node.tag == _YAML_TAG + "null":
        return "null"
    return repr(node.value)


def _type_name(kind) -> str:
    if dataclasses.is_dataclass(kind):
        return f"a mapping of {kind.__name__} fields"
    if typing.get_origin(kind) is list:
        return f"a list of {_type_name(typing.get_args(kind)[0])}s"
    return {float: "number", int: "integer", bool: "boolean (true or false)",
            str: "string"}.get(kind, getattr(kind, "__name__", str(kind)))


def _at(where: str, node) -> str:
    """``where`` with the node's line, unless ``where`` is a flag (one line of text)."""
    if where.startswith("--") or node is None:
        return where
    return f"{where} line {node.start_mark.line + 1}"


def _check_node(node, kind, path: str, where: str) -> None:
    """Raises ConfigError unless the YAML ``node`` can load as the field type ``kind``.

    ``path`` is the dotted field path, ``where`` the source (a file, or a flag) for
    the message; the node's line is added when the source is a file.
    """
    import yaml

    def refuse(expected: str):
        raise ConfigError(f"{_at(where, node)}: {path or 'the scenario'} must be {expected}, "
                          f"got {_node_kind(node)}")

    if dataclasses.is_dataclass(kind):
        if not isinstance(node, yaml.MappingNode):
            refuse(_type_name(kind))
        fields = {item.name: item.type for item in dataclasses.fields(kind)}
        for key_node, value_node in node.value:
            key = key_node.value
            if key == "<<":  # a YAML merge key: its mapping(s) hold fields of this schema
                merged = value_node.value if isinstance(value_node, yaml.SequenceNode) \
                    else [value_node]
                for item in merged:
                    _check_node(item, kind, path, where)
                continue
            if key not in fields:
                name = f"{path}.{key}" if path else key
                from drake_handmpc.config import REMOVED_FIELDS

                if (kind.__name__, key) in REMOVED_FIELDS:
                    raise ConfigError(f"{_at(where, key_node)}: {name} "
                                      f"{REMOVED_FIELDS[(kind.__name__, key)]}")
                raise ConfigError(f"{_at(where, key_node)}: unknown field {name} (not in "
                                  f"{kind.__name__}); known: {sorted(fields)}")
            _check_node(value_node, fields[key], f"{path}.{key}" if path else key, where)
        return
    if typing.get_origin(kind) is list:
        if not isinstance(node, yaml.SequenceNode):
            refuse(_type_name(kind))
        (item_kind,) = typing.get_args(kind)
        for index, item in enumerate(node.value):
            _check_node(item, item_kind, f"{path}[{index}]", where)
        return
    if not isinstance(node, yaml.ScalarNode) or node.tag == _YAML_TAG + "null":
        refuse(f"a {_type_name(kind)}")
    tag = node.tag[len(_YAML_TAG):] if node.tag.startswith(_YAML_TAG) else node.tag
    if kind is bool:
        if tag != "bool":
            refuse(f"a {_type_name(kind)}")
    elif kind is int:
        if tag != "int":
            refuse(f"an {_type_name(kind)}")
    elif kind is str:
        if tag != "str":
            refuse(f"a {_type_name(kind)} (quote it)")
    elif kind is float and tag not in ("int", "float"):
        try:  # PyYAML reads 1e-3 as a string; Drake's loader reads it as a number
            float(node.value)
        except ValueError:
            refuse(f"a {_type_name(kind)}")
        if tag != "str":
            refuse(f"a {_type_name(kind)}")


def _compose_yaml(text: str, where: str):
    """The YAML node tree of ``text``; a syntax error becomes a ConfigError naming
    ``where`` and the line."""
    import yaml

    try:
        return yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        line = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(error, "problem", None) or str(error)
        raise ConfigError(f"{where}{line}: invalid YAML: {problem}") from None


def _read_scenario_file(filename) -> str:
    """The text of a scenario file; a missing file, a folder or an OS error becomes a
    ConfigError naming the file."""
    path = Path(filename)
    if not path.exists():
        raise ConfigError(f"scenario file {str(path)!r} does not exist")
    if path.is_dir():
        raise ConfigError(f"scenario file {str(path)!r} is a folder, not a YAML file")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"scenario file {str(path)!r} cannot be read: {error}") from None


def check_scenario_yaml(text: str, where: str, scenario_name: str | None = None) -> None:
    """Raises ConfigError (naming ``where``, the field path, the expected type and, for a
    file, the line) unless ``text`` loads as a Scenario: a mapping of Scenario fields, or
    with ``scenario_name`` a mapping whose key ``scenario_name`` is one."""
    import yaml

    root = _compose_yaml(text, where)
    if root is None:
        if scenario_name is None and not where.startswith("--"):
            raise ConfigError(f"{where}: the file is empty; expected a mapping of "
                              "Scenario fields")
        if scenario_name is None:
            raise ConfigError(f"{where} {text!r} is empty; expected a YAML mapping such as "
                              "'{simulation: {duration_s: 1.0}}'")
    if scenario_name is not None:
        if not isinstance(root, yaml.MappingNode):
            raise ConfigError(f"{where}: expected a mapping of scenario names, got "
                              f"{_node_kind(root) if root is not None else 'nothing'}")
        children = {key.value: value for key, value in root.value}
        if scenario_name not in children:
            raise ConfigError(f"--scenario-name {scenario_name!r} is not in {where}; known: "
                              f"{sorted(children)}")
        root = children[scenario_name]
    _check_node(root, Scenario, "", where)


def check_scenario_arguments(scenario_file, scenario_name, overrides: str) -> None:
    """Checks the ``--scenario``, ``--scenario-name`` and ``--set`` flags before a command
    runs; raises ConfigError naming the flag (and the file, field and line)."""
    if scenario_name is not None and not str(scenario_name).strip():
        raise ConfigError(f"--scenario-name {scenario_name!r} must not be empty")
    if scenario_file is None:
        if scenario_name is not None and scenario_name not in list_scenarios():
            raise ConfigError(f"--scenario-name {scenario_name!r} is not a shipped scenario "
                              f"(and no --scenario file is given); known: "
                              f"{sorted(list_scenarios())}")
    else:
        check_scenario_yaml(_read_scenario_file(scenario_file), str(scenario_file),
                            scenario_name)
    check_scenario_yaml(overrides, "--set")


def load_scenario(
    filename: str | Path | None = None,
    scenario_name: str | None = None,
    scenario_text: str = "{}",
) -> Scenario:
    """Loads a Scenario in three layers and validates it.

    Args:
        filename: a YAML file; if None the named shipped scenario is used.
        scenario_name: the top-level key in the file (None: the file IS one scenario
            mapping, or with ``filename=None`` the shipped scenario ``default``).
        scenario_text: inline YAML merged on top, e.g. ``"{simulation: {duration_s: 1}}"``.
    Returns:
        the validated Scenario. Raises ConfigError naming the first invalid field.
    """
    from pydrake.common.yaml import yaml_load_typed

    if filename is None:
        scenario_name = scenario_name or "default"
        registry = list_scenarios()
        if scenario_name not in registry:
            raise ConfigError(
                f"scenario_name={scenario_name!r} is not shipped; known: {sorted(registry)}"
            )
        filename = registry[scenario_name]
    # The loader reports schema mismatches as RuntimeError, KeyError, TypeError,
    # ValueError or (a mapping where a list belongs) AssertionError.
    errors = (RuntimeError, KeyError, TypeError, ValueError, AssertionError)
    # Check the YAML first: the loader's own errors name neither the field nor the line.
    check_scenario_yaml(_read_scenario_file(filename), str(filename), scenario_name)
    check_scenario_yaml(scenario_text, "scenario_text")
    try:
        scenario = yaml_load_typed(
            schema=Scenario, filename=str(filename), child_name=scenario_name,
            defaults=Scenario(),
        )
    except errors as error:
        raise ConfigError(
            f"cannot load scenario {scenario_name!r} from {filename}: "
            f"{type(error).__name__}: {error}") from None
    if scenario_name is not None and scenario.name == "unnamed":
        scenario.name = scenario_name
    try:
        scenario = yaml_load_typed(schema=Scenario, data=scenario_text, defaults=scenario)
    except errors as error:
        raise ConfigError(
            f"cannot apply scenario_text={scenario_text!r}: {type(error).__name__}: {error}"
        ) from None
    return scenario.validate()


# ---------------------------------------------------------------------------------------
# The diagram.


@dataclass
class DiagramHandles:
    """The systems inside a scenario diagram, for reading their outputs and contexts.

    ``loggers`` maps a signal name (the keys of :class:`SimulationLog` arrays) to its
    VectorLogSink. Entries that a task does not use are None.
    """

    plant: typing.Any
    scene_graph: typing.Any
    humanoid: typing.Any  # ModelInstanceIndex
    q0: np.ndarray
    controller: typing.Any
    hand_force_sensor: typing.Any
    com_estimator: typing.Any
    push: typing.Any
    fall_monitor: typing.Any
    com_reference: typing.Any
    walking_mpc: typing.Any = None
    reach: typing.Any = None
    footstep_vector: typing.Any = None
    hand_planner: typing.Any = None
    hand_adapter: typing.Any = None
    loggers: dict = field(default_factory=dict)


def _add_ground(plant, friction_mu: float) -> None:
    from pydrake.geometry import Box
    from pydrake.math import RigidTransform

    # A 40 m x 40 m slab with its top at z = 0 (a HalfSpace would do the same for point
    # contact, but makes SAP warn about deformable contact on every build).
    X_WG = RigidTransform([0.0, 0.0, -0.5])
    slab = Box(40.0, 40.0, 1.0)
    plant.RegisterCollisionGeometry(
        plant.world_body(), X_WG, slab, "ground", _rigid_properties(friction_mu)
    )
    plant.RegisterVisualGeometry(
        plant.world_body(), X_WG, slab, "ground_visual", np.array([0.5, 0.5, 0.45, 1.0])
    )

# Hand hydroelastic material (used only with contact_model "hydroelastic_with_fallback"):
# a soft rubber-like cover. Modulus in Pa, Hunt-Crossley dissipation in s/m, mesh
# resolution hint in m.
HAND_HYDROELASTIC_MODULUS_PA = 1e6
HAND_HUNT_CROSSLEY_DISSIPATION_S_PER_M = 5.0
HAND_MESH_RESOLUTION_M = 0.01


def _rigid_properties(friction_mu: float):
    """Proximity properties of the environment: friction, and rigid hydroelastic (which
    only matters under the hydroelastic contact model; point contact ignores it)."""
    from pydrake.geometry import (
        AddContactMaterial,
        AddRigidHydroelasticProperties,
        ProximityProperties,
    )
    from pydrake.multibody.plant import CoulombFriction

    properties = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(friction_mu, friction_mu),
                       properties=properties)
    AddRigidHydroelasticProperties(properties)
    return properties


def _assign_robot_materials(plant, scene_graph, instance, scenario: "Scenario") -> None:
    """Sets the robot's contact friction so every contact has exactly the configured mu.

    Drake combines two friction coefficients as 2 a b / (a + b); giving the feet the
    ground's mu and the hands the wall's makes the combination that mu. With the
    hydroelastic model the hands also get a compliant hydroelastic cover (the feet keep
    point contact at their corner spheres, by fallback).
    """
    from pydrake.geometry import (
        AddCompliantHydroelasticProperties,
        ProximityProperties,
        RoleAssign,
    )
    from pydrake.multibody.plant import CoulombFriction

    from drake_handmpc import humanoid

    inspector = scene_graph.model_inspector()
    source_id = plant.get_source_id()
    materials = {name: scenario.simulation.ground_friction_mu for name in humanoid.FOOT_BODIES}
    materials.update({name: scenario.wall.friction_mu for name in humanoid.HAND_BODIES})
    hydroelastic = scenario.simulation.contact_model != "point"
    for body_name, mu in materials.items():
        body = plant.GetBodyByName(body_name, instance)
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            properties = ProximityProperties(inspector.GetProximityProperties(geometry_id))
            properties.UpdateProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
            if hydroelastic and body_name in humanoid.HAND_BODIES:
                AddCompliantHydroelasticProperties(
                    HAND_MESH_RESOLUTION_M, HAND_HYDROELASTIC_MODULUS_PA, properties)
                properties.UpdateProperty("material", "hunt_crossley_dissipation",
                                          HAND_HUNT_CROSSLEY_DISSIPATION_S_PER_M)
            scene_graph.AssignRole(source_id, geometry_id, properties, RoleAssign.kReplace)


def _add_wall(plant, wall: WallConfig) -> None:
    """The wall: body ``wall`` (model instance ``wall``) welded to world, a box collision
    geometry with the wall's friction, one small visual-only sphere per candidate, and a
    box patch (collision and visual) for every candidate whose normal or friction differs
    from the wall's (:func:`candidate_needs_patch`)."""
    from pydrake.geometry import Box, Sphere
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.tree import SpatialInertia

    instance = plant.AddModelInstance("wall")
    # Massless: a welded body's mass still enters the plant's CoM and total mass, which
    # the controller and the CoM estimator read.
    body = plant.AddRigidBody("wall", instance, SpatialInertia.Zero())
    X_WA = RigidTransform(RotationMatrix(wall.rotation_WA()), wall.origin_W())
    plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WA)
    thickness, width, height = wall.size_m
    X_AB = RigidTransform([-0.5 * thickness, 0.0, 0.5 * height])  # box centre in A
    box = Box(thickness, width, height)
    plant.RegisterCollisionGeometry(
        body, X_AB, box, "wall_collision", _rigid_properties(wall.friction_mu)
    )
    plant.RegisterVisualGeometry(body, X_AB, box, "wall_visual",
                                 np.array([0.75, 0.7, 0.6, 0.6]))
    for candidate in wall.candidates:
        plant.RegisterVisualGeometry(
            body, RigidTransform(np.asarray(candidate.position_m, dtype=float)), Sphere(0.02),
            f"candidate_{candidate.name}", np.array([0.1, 0.7, 0.2, 1.0]),
        )
        if candidate_needs_patch(wall, candidate):
            X_AP, size = candidate_patch_pose(candidate)
            patch = Box(*size)
            surface_mu = candidate.surface_mu or wall.friction_mu
            plant.RegisterCollisionGeometry(
                body, X_AP, patch, f"patch_{candidate.name}",
                _rigid_properties(patch_friction(wall.friction_mu, surface_mu)))
            shade = min(surface_mu, 1.0)
            plant.RegisterVisualGeometry(body, X_AP, patch, f"patch_{candidate.name}_visual",
                                         np.array([0.2, 0.3 + 0.5 * shade, 0.9, 0.8]))


PATCH_SIZE_M = (0.2, 0.3, 0.3)
"""A candidate's surface patch: depth along -normal (mostly hidden inside the wall), and
its face's two sides, in meters."""


def candidate_needs_patch(wall: WallConfig, candidate: CandidateConfig) -> bool:
    """True when a candidate's surface differs from the wall's own (its normal is rotated
    or it has a ``surface_mu``): it then gets a box patch of its own (see _add_wall)."""
    normal = np.asarray(candidate.normal, dtype=float)
    normal = normal / np.linalg.norm(normal)
    return bool(np.linalg.norm(normal - np.array([1.0, 0.0, 0.0])) > 1e-9
                or candidate.surface_mu > 0.0)


def candidate_patch_pose(candidate: CandidateConfig):
    """(X_AP, size): the pose in the wall frame A of the candidate's patch box (its
    outer face through the candidate point, its x axis the candidate's normal) and the
    box size in meters."""
    from pydrake.math import RigidTransform, RotationMatrix

    n = np.asarray(candidate.normal, dtype=float)
    n = n / np.linalg.norm(n)
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    b = np.cross(helper, n)
    b /= np.linalg.norm(b)
    t = np.cross(n, b)
    R_AP = RotationMatrix(np.column_stack([n, b, t]))
    centre = np.asarray(candidate.position_m, dtype=float) - 0.5 * PATCH_SIZE_M[0] * n
    return RigidTransform(R_AP, centre), PATCH_SIZE_M


def patch_friction(hand_mu: float, contact_mu: float) -> float:
    """The patch's own Coulomb coefficient so that Drake's combination with the hand's,
    2 a b / (a + b), is ``contact_mu`` (the hand carries the wall's coefficient a).

    Raises ConfigError unless 0 < contact_mu < 2 hand_mu (the combination's range)."""
    if not 0.0 < contact_mu < 2.0 * hand_mu:
        raise ConfigError(f"candidate mu={contact_mu!r} must lie in (0, 2 x wall.friction_mu="
                          f"{2.0 * hand_mu!r}) to be realizable against the hand")
    return contact_mu * hand_mu / (2.0 * hand_mu - contact_mu)


def wall_no_step_half_planes(scenario: "Scenario", min_distance_m: float | None = None) -> list:
    """Footstep half-planes keeping foot centres ``min_distance_m`` from the wall surface
    (default: ``wall.foot_clearance_m``).

    With n the wall's outward normal (xy, unit) and p_A its surface origin, a footstep
    centre p must satisfy ``n . p >= n . p_A + min_distance_m``. Empty without a wall.
    """
    from drake_handmpc.walking_mpc import NoStepHalfPlane

    if not scenario.wall.enabled:
        return []
    if min_distance_m is None:
        min_distance_m = scenario.wall.foot_clearance_m
    normal = scenario.wall.rotation_WA()[:2, 0]
    offset = float(normal @ scenario.wall.origin_W()[:2]) + min_distance_m
    return [NoStepHalfPlane(normal_xy=(float(normal[0]), float(normal[1])), offset_m=offset)]


def build_diagram(scenario: "Scenario"):
    """Builds the scenario's Diagram; returns ``(diagram, DiagramHandles)``.

    Exported ports: outputs ``robot_state`` (plant state), ``com_state`` (6),
    ``com_desired`` (9), ``hand_force_measured`` (3), ``hand_force_true`` (3),
    ``actuation`` (31), ``controller_status``, ``contact_results``, ``fall_signals`` (2),
    ``body_poses``, ``query_object``; and for walking ``walking_plan``,
    ``footstep_plan``, ``zmp_slack``. In the ``demo`` task nothing drives the hand here
    (a zero N_D goes to the MPC); use :func:`populate_diagram` with
    ``connect_hand=False`` to wire a hand planner before building.
    """
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    handles = populate_diagram(builder, scenario)
    diagram = builder.Build()
    diagram.set_name(f"scenario_{scenario.name}")
    return diagram, handles


def add_scenario_plant(builder, scenario: "Scenario"):
    """Adds the scenario's finalized plant (ground, wall, humanoid, contact materials,
    nominal default positions) with its SceneGraph to ``builder``.

    Returns ``(plant, scene_graph, humanoid_instance, q0)``.
    """
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig

    from drake_handmpc import humanoid

    scenario = scenario.validate()
    sim = scenario.simulation
    plant_config = MultibodyPlantConfig(
        time_step=sim.time_step_s,
        contact_model=sim.contact_model,
        discrete_contact_approximation=sim.discrete_contact_approximation,
    )
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    plant.set_name("plant")
    _add_ground(plant, sim.ground_friction_mu)
    if scenario.wall.enabled:
        _add_wall(plant, scenario.wall)
    instance = humanoid.add_humanoid(plant, scene_graph)
    _assign_robot_materials(plant, scene_graph, instance, scenario)
    plant.Finalize()
    q0 = humanoid.nominal_positions(
        plant, instance, x_W=scenario.initial_position_m[0], y_W=scenario.initial_position_m[1],
        yaw=scenario.initial_yaw_rad,
    )
    plant.SetDefaultPositions(q0)
    return plant, scene_graph, instance, q0


def populate_diagram(builder, scenario: "Scenario", connect_hand: bool = True):
    """Adds the scenario's systems to ``builder`` (not built); returns DiagramHandles.

    With ``connect_hand=False`` the controller's ``hand_mode``, ``hand_target``,
    ``hand_force_desired`` and ``hand_contact_normal`` inputs and the MPC's
    ``reach_delay_steps`` input stay unconnected for the caller (the reach task's
    commander is not added either). Loggers are added for every signal the summaries
    use; the exported ports are those listed in :func:`build_diagram`.
    """
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

    from drake_handmpc import humanoid
    from drake_handmpc.systems.hand_force_sensor import HandForceSensor
    from drake_handmpc.systems.scenario_sources import (
        ComStateEstimator,
        FallMonitor,
        FootstepPlanVector,
        PushForceSource,
        ReachCommander,
    )
    from drake_handmpc.whole_body.controller import WholeBodyController

    scenario = scenario.validate()
    sim = scenario.simulation
    plant, scene_graph, instance, q0 = add_scenario_plant(builder, scenario)

    hand_side = scenario.whole_body.hand
    hand_body = plant.GetBodyByName(f"{hand_side}_hand", instance)
    period = scenario.whole_body.control_period_s

    controller = builder.AddNamedSystem(
        "controller",
        WholeBodyController(plant, scenario.whole_body, q0, humanoid.SOLE_CORNERS_IN_SOLE),
    )
    builder.Connect(plant.get_state_output_port(), controller.GetInputPort("robot_state"))
    builder.Connect(controller.GetOutputPort("actuation"), plant.get_actuation_input_port())

    sensor = builder.AddNamedSystem("hand_force_sensor", HandForceSensor(
        plant, hand_body, noise_std_n=sim.hand_force_noise_std_n, bias_n=sim.hand_force_bias_n,
        random_seed=sim.random_seed, sample_period_s=period,
    ))
    builder.Connect(plant.get_contact_results_output_port(),
                    sensor.get_contact_results_input_port())
    builder.Connect(sensor.get_hand_force_measured_output_port(),
                    controller.GetInputPort("hand_force_measured"))

    com_estimator = builder.AddNamedSystem(
        "com_estimator", ComStateEstimator(plant, [instance]))
    builder.Connect(plant.get_state_output_port(), com_estimator.get_robot_state_input_port())

    push = builder.AddNamedSystem("push", PushForceSource(
        plant, plant.GetBodyByName("torso", instance), scenario.push.force_vector(),
        scenario.push.start_s, scenario.push.duration_s,
    ))
    if scenario.push.force_n > 0.0 and scenario.push.duration_s > 0.0:
        # Unconnected when there is no push: the plant evaluates this input every step
        # (0.08 ms per call measured, ~3 % of a walking run).
        builder.Connect(push.get_spatial_forces_output_port(),
                        plant.get_applied_spatial_force_input_port())

    fall_monitor = builder.AddNamedSystem("fall_monitor", FallMonitor(
        plant, instance, plant.GetBodyByName(humanoid.BASE_BODY_NAME, instance),
        [plant.GetBodyByName(name, instance)
         for name in humanoid.FOOT_BODIES + humanoid.HAND_BODIES],
    ))
    builder.Connect(plant.get_body_poses_output_port(), fall_monitor.get_body_poses_input_port())
    builder.Connect(plant.get_contact_results_output_port(),
                    fall_monitor.get_contact_results_input_port())

    walking_mpc = None
    footstep_vector = None
    if scenario.task in ("walk", "demo"):
        from drake_handmpc.systems.walking_mpc_system import WalkingMpcSystem

        walking_mpc = builder.AddNamedSystem("walking_mpc", _make_walking_mpc_system(
            WalkingMpcSystem.from_config, scenario, plant, q0, instance))
        builder.Connect(com_estimator.get_com_state_output_port(),
                        walking_mpc.GetInputPort("com_state"))
        if connect_hand and scenario.task == "walk":
            zero_delay = builder.AddNamedSystem("reach_delay_steps", ConstantVectorSource([0.0]))
            builder.Connect(zero_delay.get_output_port(),
                            walking_mpc.GetInputPort("reach_delay_steps"))
        builder.Connect(walking_mpc.GetOutputPort("com_desired"),
                        controller.GetInputPort("com_desired"))
        builder.Connect(walking_mpc.GetOutputPort("footstep_plan"),
                        controller.GetInputPort("footstep_plan"))
        com_reference = walking_mpc
        com_desired_port = walking_mpc.GetOutputPort("com_desired")
        footstep_vector = builder.AddNamedSystem("footstep_vector", FootstepPlanVector(
            walking_mpc.GetOutputPort("footstep_plan").Allocate()))
        builder.Connect(walking_mpc.GetOutputPort("footstep_plan"),
                        footstep_vector.get_footstep_plan_input_port())
        for name in ("walking_plan", "footstep_plan", "zmp_slack"):
            builder.ExportOutput(walking_mpc.GetOutputPort(name), name)
    else:
        com0 = _nominal_com(plant, q0)
        com_reference = builder.AddNamedSystem(
            "com_reference", ConstantVectorSource(np.concatenate([com0, np.zeros(6)])))
        com_desired_port = com_reference.get_output_port()
        builder.Connect(com_desired_port, controller.GetInputPort("com_desired"))

    reach = None
    if scenario.task == "reach" and connect_hand:
        candidate = scenario.reach_candidate()
        config = scenario.reach
        reach = builder.AddNamedSystem("reach", ReachCommander(
            plant, plant.GetFrameByName(f"{hand_side}_palm", instance),
            scenario.wall.candidate_position_W(candidate),
            scenario.wall.candidate_normal_W(candidate),
            hand_radius_m=humanoid.HAND_RADIUS_M, press_depth_m=config.press_depth_m,
            force_n=config.force_n, start_s=config.start_s, approach_s=config.approach_s,
            force_ramp_s=config.force_ramp_s, contact_threshold_n=config.contact_threshold_n,
            hold_s=config.hold_s, period_s=period,
        ))
        builder.Connect(plant.get_state_output_port(), reach.get_robot_state_input_port())
        builder.Connect(sensor.get_hand_force_measured_output_port(),
                        reach.get_hand_force_measured_input_port())
        for name in ("hand_mode", "hand_target", "hand_force_desired", "hand_contact_normal"):
            builder.Connect(reach.GetOutputPort(name), controller.GetInputPort(name))

    hand_planner = None
    hand_adapter = None
    command_vectors = None
    if scenario.task == "demo" and connect_hand:
        hand_planner, hand_adapter, command_vectors = _add_hand_planner(
            builder, scenario, plant, instance, controller, walking_mpc, com_estimator, sensor)

    builder.ExportOutput(plant.get_state_output_port(), "robot_state")
    builder.ExportOutput(com_estimator.get_com_state_output_port(), "com_state")
    builder.ExportOutput(com_desired_port, "com_desired")
    builder.ExportOutput(sensor.get_hand_force_measured_output_port(), "hand_force_measured")
    builder.ExportOutput(sensor.get_hand_force_true_output_port(), "hand_force_true")
    builder.ExportOutput(controller.GetOutputPort("actuation"), "actuation")
    builder.ExportOutput(controller.GetOutputPort("controller_status"), "controller_status")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(fall_monitor.get_fall_signals_output_port(), "fall_signals")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")

    log_period = sim.log_period_s
    loggers = {
        "state": LogVectorOutput(plant.get_state_output_port(), builder, log_period),
        "com": LogVectorOutput(com_estimator.get_com_state_output_port(), builder, log_period),
        "com_desired": LogVectorOutput(com_desired_port, builder, log_period),
        "hand_force_measured": LogVectorOutput(
            sensor.get_hand_force_measured_output_port(), builder, log_period),
        "hand_force_true": LogVectorOutput(
            sensor.get_hand_force_true_output_port(), builder, log_period),
        "hand_slip_speed": LogVectorOutput(
            sensor.get_hand_slip_speed_output_port(), builder, log_period),
        "actuation": LogVectorOutput(controller.GetOutputPort("actuation"), builder, log_period),
        "fall_signals": LogVectorOutput(
            fall_monitor.get_fall_signals_output_port(), builder, log_period),
    }
    if footstep_vector is not None:
        loggers["footstep"] = LogVectorOutput(
            footstep_vector.get_footstep_vector_output_port(), builder, log_period)
    if reach is not None:
        loggers["hand_mode"] = LogVectorOutput(reach.get_hand_mode_output_port(), builder,
                                               log_period)
        loggers["hand_force_desired"] = LogVectorOutput(
            reach.get_hand_force_desired_output_port(), builder, log_period)
        loggers["hand_target"] = LogVectorOutput(reach.get_hand_target_output_port(), builder,
                                                 log_period)
    if hand_planner is not None:
        loggers["hand_mode"] = LogVectorOutput(command_vectors.GetOutputPort("hand_mode"),
                                               builder, log_period)
        loggers["hand_force_desired"] = LogVectorOutput(
            command_vectors.GetOutputPort("hand_force_desired"), builder, log_period)
        loggers["hand_target"] = LogVectorOutput(hand_adapter.GetOutputPort("hand_target"),
                                                 builder, log_period)
        loggers["chosen_contact"] = LogVectorOutput(
            command_vectors.GetOutputPort("chosen_contact"), builder, log_period)
        builder.ExportOutput(hand_planner.GetOutputPort("planner_status"), "planner_status")
    for name, logger in loggers.items():
        logger.set_name(f"log_{name}")

    return DiagramHandles(
        plant=plant, scene_graph=scene_graph, humanoid=instance, q0=q0, controller=controller,
        hand_force_sensor=sensor, com_estimator=com_estimator, push=push,
        fall_monitor=fall_monitor, com_reference=com_reference, walking_mpc=walking_mpc,
        reach=reach, footstep_vector=footstep_vector, hand_planner=hand_planner,
        hand_adapter=hand_adapter, loggers=loggers,
    )


def _add_hand_planner(builder, scenario, plant, instance, controller, walking_mpc,
                      com_estimator, sensor):
    """Stage 2: the hand contact planner between the MPC and the controller; returns the
    planner, the palm adapter and the HandCommandVectors that unpacks its command."""
    from drake_handmpc import humanoid
    from drake_handmpc.systems.hand_contact_planner_system import (
        HandCommandVectors,
        HandContactPlannerSystem,
    )
    from drake_handmpc.systems.scenario_sources import HandPlannerAdapter

    candidates = scenario.wall.contact_candidates() if scenario.wall.enabled else []
    side = scenario.whole_body.hand
    planner = builder.AddNamedSystem("hand_planner", HandContactPlannerSystem(
        candidates, scenario.contact_planner, scenario.robot,
        mpc_period_s=scenario.mpc.period_s, horizon_steps=scenario.mpc.horizon_steps,
        enabled=scenario.hand_enabled,
    ))
    adapter = builder.AddNamedSystem("hand_adapter", HandPlannerAdapter(
        plant, plant.GetFrameByName(f"{side}_palm", instance),
        plant.GetFrameByName(f"{side}_shoulder", instance), humanoid.HAND_RADIUS_M,
        contact_threshold_n=scenario.reach.contact_threshold_n,
        press_depth_m=scenario.reach.press_depth_m,
        contact_hold_s=scenario.reach.contact_hold_s,
        period_s=scenario.whole_body.control_period_s,
    ))
    builder.Connect(plant.get_state_output_port(), adapter.GetInputPort("robot_state"))
    builder.Connect(sensor.get_hand_force_measured_output_port(),
                    adapter.GetInputPort("hand_force_measured"))
    builder.Connect(walking_mpc.GetOutputPort("walking_plan"),
                    planner.GetInputPort("walking_plan"))
    builder.Connect(com_estimator.get_com_state_output_port(), planner.GetInputPort("com_state"))
    for name in ("hand_position", "shoulder_position", "hand_contact"):
        builder.Connect(adapter.GetOutputPort(name), planner.GetInputPort(name))
    builder.Connect(planner.GetOutputPort("hand_command"), adapter.GetInputPort("hand_command"))
    builder.Connect(planner.GetOutputPort("reach_delay_steps"),
                    walking_mpc.GetInputPort("reach_delay_steps"))
    # The controller takes plain vectors: the mode and force come from the command; the
    # palm target and the contact normal from the adapter (the command's surface point
    # moved out by the hand radius, and its candidate's normal).
    command_vectors = builder.AddNamedSystem("hand_command_vectors", HandCommandVectors())
    builder.Connect(planner.GetOutputPort("hand_command"),
                    command_vectors.get_hand_command_input_port())
    builder.Connect(command_vectors.GetOutputPort("hand_mode"),
                    controller.GetInputPort("hand_mode"))
    builder.Connect(command_vectors.GetOutputPort("hand_force_desired"),
                    controller.GetInputPort("hand_force_desired"))
    builder.Connect(adapter.GetOutputPort("hand_target"), controller.GetInputPort("hand_target"))
    builder.Connect(adapter.GetOutputPort("hand_contact_normal"),
                    controller.GetInputPort("hand_contact_normal"))
    return planner, adapter, command_vectors


def _nominal_com(plant, q0) -> np.ndarray:
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    return plant.CalcCenterOfMassPositionInWorld(context).copy()


def _make_walking_mpc_system(system_class, scenario, plant, q0, instance):
    """The Stage-1 MPC system, started from the robot's actual feet."""
    from drake_handmpc.walking_mpc import Footholds

    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    feet = {
        side: plant.GetFrameByName(f"{side}_sole", instance).CalcPoseInWorld(
            context).translation()[:2].copy()
        for side in ("left", "right")
    }
    return system_class(
        robot=scenario.robot, gait=scenario.gait, mpc=scenario.mpc,
        no_step_half_planes=wall_no_step_half_planes(scenario),
        initial_footholds=Footholds(left_xy=feet["left"], right_xy=feet["right"]),
        reference_velocity_xy=np.asarray(scenario.walk_velocity_mps, dtype=float),
        initial_com_xy=_nominal_com(plant, q0)[:2],
    )


# ---------------------------------------------------------------------------------------
# Simulation and its log.


NO_FALL = float("nan")
"""``SimulationLog.fall_time_s`` of a run without a fall (an npz holds no None)."""


@dataclass
class SimulationLog:
    """What one run recorded, sampled every ``simulation.log_period_s`` (T samples).

    Arrays: ``times_s`` (T,) s; ``q`` (T, nq) and ``v`` (T, nv) plant positions (rad, m)
    and velocities; ``com`` (T, 6) CoM position (m) and velocity (m/s); ``com_desired``
    (T, 9) position, velocity, acceleration; ``hand_force_measured``, ``hand_force_true``,
    ``hand_force_desired`` (T, 3) N, world, ON the robot; ``hand_mode`` (T,);
    ``hand_target`` (T, 3) m; ``palm_position`` (T, 3) m; ``sole_positions`` (T, 2, 3) m
    (left, right); ``actuation`` (T, na) N m; ``fall_signals`` (T, 2) pelvis height (m)
    and forbidden-contact flag; ``footstep`` (T, 8) the MPC footstep plan (see
    ``systems.scenario_sources.FOOTSTEP_VECTOR_SIZE``; zeros when not walking).
    Scalars: wall time, real-time factor, QP and MPC failure counts, the fall verdict.
    """

    scenario_name: str
    task: str
    times_s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    com: np.ndarray
    com_desired: np.ndarray
    hand_force_measured: np.ndarray
    hand_force_true: np.ndarray
    hand_force_desired: np.ndarray
    hand_mode: np.ndarray
    hand_target: np.ndarray
    palm_position: np.ndarray
    sole_positions: np.ndarray
    actuation: np.ndarray
    fall_signals: np.ndarray
    footstep: np.ndarray
    hand_normal: np.ndarray
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float
    qp_solves: int
    qp_failures: int
    gravity_fallbacks: int
    mpc_failures: int
    fell: bool
    # The fall time in seconds; NO_FALL (NaN) when the robot did not fall (summaries: null).
    fall_time_s: float
    error: str = ""
    # Why it fell (falls.FALL_REASONS), "" for no fall.
    fall_reason: str = ""
    # (T,) the hand planner's chosen candidate index (-1: none); empty without a planner.
    chosen_contact: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # (T,) largest slip speed of the hand's point contacts, m/s (contact results).
    hand_slip_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # max |S| over the walking plans the hand planner read before its first contact, m
    # (the whole run without contact); NaN without a hand planner.
    max_slack_before_contact_m: float = float("nan")
    # Names of the columns of q (nq,), v (nv,) and actuation (na,), as the plant gives them.
    position_names: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))
    velocity_names: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))
    actuator_names: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))

    def until_fall(self) -> "SimulationLog":
        """The log up to the fall time (itself when the robot did not fall): what summaries,
        metrics and figures are computed from. The run goes on ``FALL_STOP_MARGIN_S`` past
        the fall; ``log.npz`` keeps that too."""
        if not self.fell or not np.isfinite(self.fall_time_s):
            return self
        keep = np.asarray(self.times_s) <= self.fall_time_s + 1e-9
        count = len(keep)
        values = {}
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if isinstance(value, np.ndarray) and value.ndim >= 1 and len(value) == count:
                value = value[keep]
            values[item.name] = value
        return SimulationLog(**values)

    def save_npz(self, path) -> Path:
        """Writes every field into one compressed ``.npz`` file; returns its path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = {item.name: np.asarray(getattr(self, item.name))
                for item in dataclasses.fields(self)}
        # What each array is: the per-sample signals (first axis: times_s) by name.
        count = len(self.times_s)
        data["signal_names"] = np.array(
            [name for name, value in data.items()
             if value.ndim >= 1 and len(value) == count and name != "times_s"], dtype=str)
        np.savez_compressed(path, **data)
        return path

    @staticmethod
    def load_npz(path) -> "SimulationLog":
        """Reads a file written by :meth:`save_npz`."""
        with np.load(path, allow_pickle=False) as data:
            values = {}
            for item in dataclasses.fields(SimulationLog):
                if item.name not in data and item.default_factory is not dataclasses.MISSING:
                    continue  # a file written before this field existed: its default
                value = data[item.name]
                if item.type in (str, "str"):
                    value = str(value)
                elif item.type in (float, "float"):
                    value = float(value)
                elif item.type in (int, "int"):
                    value = int(value)
                elif item.type in (bool, "bool"):
                    value = bool(value)
                values[item.name] = value
        return SimulationLog(**values)


def _log_data(logger, context, size: int, times=None):
    log = logger.FindLog(context)
    data = log.data().T.copy()
    if times is not None and data.shape[0] != len(times):
        data = data[: len(times)]
    return log.sample_times().copy(), data.reshape(-1, size)


def simulate(scenario: "Scenario", progress: bool = False) -> SimulationLog:
    """Builds and runs the scenario for ``simulation.duration_s``; returns the log.

    No visualizer is attached. ``progress`` shows a tqdm bar (on stderr) in simulated
    seconds. The run stops ``falls.FALL_STOP_MARGIN_S`` after a fall
    (:class:`drake_handmpc.falls.FallStop`, checked at every logged sample, so the log's
    first fallen sample is the monitor's): ``fall_time_s`` and ``fall_reason`` say when
    and why, ``sim_time_s`` where the run ended. A run that the simulator aborts (e.g. a
    solver exception) returns the log up to that time with ``error`` set and ``fell``
    true (``fall_reason`` "simulation_error"); it never raises for a failed physics step.
    """
    import time as wall_clock

    from pydrake.systems.analysis import Simulator

    from drake_handmpc import humanoid
    from drake_handmpc.falls import FallStop, fall_reason, fell_from_log

    diagram, handles = build_diagram(scenario)
    plant = handles.plant
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(root), handles.q0)
    fall_port = handles.fall_monitor.get_fall_signals_output_port()
    fall_context = handles.fall_monitor.GetMyContextFromRoot(root)

    def fallen(_root) -> bool:
        height, flag = fall_port.Eval(fall_context)
        return bool(fall_reason(height, flag))

    fall_stop = FallStop(fallen, diagram, check_period_s=scenario.simulation.log_period_s)
    simulator.set_monitor(fall_stop)
    duration = scenario.simulation.duration_s
    chunk = 0.1
    error = ""
    bar = None
    if progress:
        from drake_handmpc.run_folder import sim_progress

        bar = sim_progress(duration, scenario.name)
    start = wall_clock.perf_counter()
    try:
        simulator.Initialize()
        t = 0.0
        while t < duration - 1e-12 and not fall_stop.stopped:
            t = min(t + chunk, duration)
            simulator.AdvanceTo(t)
            if bar is not None:
                bar.update(root.get_time() - bar.n)
    except RuntimeError as exc:
        error = f"{type(exc).__name__}: {exc}"
    finally:
        if bar is not None:
            bar.close()
    wall_time = wall_clock.perf_counter() - start
    sim_time = root.get_time()

    nq, nv = plant.num_positions(), plant.num_velocities()
    times, state = _log_data(handles.loggers["state"], root, nq + nv)
    count = len(times)

    def read(name, size):
        logger = handles.loggers.get(name)
        if logger is None:
            return np.zeros((count, size))
        data = _log_data(logger, root, size)[1]
        if data.shape[0] < count:  # a logger of a system that stopped early
            data = np.vstack([data, np.zeros((count - data.shape[0], size))])
        return data[:count]

    q, v = state[:, :nq], state[:, nq:]
    # Kinematics for the summaries, once per logged sample.
    plant_context = plant.CreateDefaultContext()
    hand = scenario.whole_body.hand
    palm_frame = plant.GetFrameByName(f"{hand}_palm", handles.humanoid)
    sole_frames = [plant.GetFrameByName(f"{side}_sole", handles.humanoid)
                   for side in humanoid.SIDES]
    palm = np.zeros((count, 3))
    soles = np.zeros((count, 2, 3))
    for k in range(count):
        if not np.all(np.isfinite(q[k])):
            continue
        plant.SetPositions(plant_context, q[k])
        palm[k] = palm_frame.CalcPoseInWorld(plant_context).translation()
        for side, frame in enumerate(sole_frames):
            soles[k, side] = frame.CalcPoseInWorld(plant_context).translation()

    status = handles.controller.GetOutputPort("controller_status").Eval(
        handles.controller.GetMyContextFromRoot(root))
    mpc_failures = 0
    if handles.walking_mpc is not None:
        mpc_failures = _mpc_failure_count(handles.walking_mpc, root)
    fall_signals = read("fall_signals", 2)
    fell, fall_time = fell_from_log(fall_signals[:, 0], fall_signals[:, 1], times)
    reason = ""
    if fell:
        first = int(np.argmin(np.abs(times - fall_time)))
        reason = fall_reason(*fall_signals[first])
    if error:
        fell = True
        if fall_time is None:
            fall_time, reason = sim_time, "simulation_error"
    hand_normal = np.zeros(3)
    if handles.reach is not None:
        hand_normal = handles.reach.normal_W
    max_slack_before_contact = float("nan")
    if handles.hand_planner is not None:
        max_slack_before_contact = handles.hand_planner.planner_state(
            handles.hand_planner.GetMyContextFromRoot(root)).max_slack_before_contact_m
    return SimulationLog(
        scenario_name=scenario.name, task=scenario.task, times_s=times, q=q, v=v,
        com=read("com", 6), com_desired=read("com_desired", 9),
        hand_force_measured=read("hand_force_measured", 3),
        hand_force_true=read("hand_force_true", 3),
        hand_force_desired=read("hand_force_desired", 3),
        hand_mode=read("hand_mode", 1)[:, 0], hand_target=read("hand_target", 3),
        palm_position=palm, sole_positions=soles,
        actuation=read("actuation", plant.num_actuators()), fall_signals=fall_signals,
        footstep=read("footstep", 8), hand_normal=hand_normal,
        sim_time_s=float(sim_time), wall_time_s=float(wall_time),
        real_time_factor=float(sim_time / wall_time) if wall_time > 0 else 0.0,
        qp_solves=int(status.solve_count), qp_failures=int(status.failure_count),
        gravity_fallbacks=int(status.gravity_fallback_count), mpc_failures=int(mpc_failures),
        fell=bool(fell), fall_time_s=float(fall_time) if fall_time is not None else NO_FALL,
        fall_reason=reason, error=error, max_slack_before_contact_m=max_slack_before_contact,
        chosen_contact=(read("chosen_contact", 1)[:, 0] if "chosen_contact" in handles.loggers
                        else np.zeros(0)),
        hand_slip_speed=read("hand_slip_speed", 1)[:, 0],
        position_names=np.array(plant.GetPositionNames(add_model_instance_prefix=False),
                                dtype=str),
        velocity_names=np.array(plant.GetVelocityNames(add_model_instance_prefix=False),
                                dtype=str),
        actuator_names=np.array(plant.GetActuatorNames(add_model_instance_prefix=False),
                                dtype=str),
    )


def _mpc_failure_count(walking_mpc, root) -> int:
    """The MPC system's failed-solve count, read through its public accessor if any."""
    context = walking_mpc.GetMyContextFromRoot(root)
    for name in ("failure_count", "failed_solve_count", "num_failures"):
        accessor = getattr(walking_mpc, name, None)
        if callable(accessor):
            return int(accessor(context))
    return 0
