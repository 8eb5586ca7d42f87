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
from drake_handmpc.errors import ConfigError
from drake_handmpc.validation import (
    require_finite_array,
    require_finite_scalar,
    require_nonnegative,
    require_positive,
)
from drake_handmpc.whole_body.config import WholeBodyControllerConfig

# TODO(H2/contact planner): compose `ContactPlannerConfig` from drake_handmpc.contact_planner
# here as `contact_planner: ContactPlannerConfig` once that module lands.

TASKS = ("stand", "walk", "reach", "demo")
"""What a scenario does: stand still, walk with the Stage-1 MPC, reach a wall candidate
and hold a force, or the full closed loop (issue 5; built elsewhere)."""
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


for _schema in (RobotConfig, GaitConfig, MpcConfig, PushConfig, WholeBodyControllerConfig):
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
        require_positive(f"{prefix}.max_normal_force_n", self.max_normal_force_n)
        return self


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
    candidates: list[CandidateConfig] = field(default_factory=list)

    def validate(self, prefix: str = "wall") -> "WallConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        _vector(f"{prefix}.position_m", self.position_m, 2)
        require_finite_scalar(f"{prefix}.yaw_rad", self.yaw_rad)
        size = _vector(f"{prefix}.size_m", self.size_m, 3)
        if np.any(size <= 0.0):
            raise ConfigError(f"{prefix}.size_m={self.size_m!r} must be > 0 in every axis")
        require_positive(f"{prefix}.friction_mu", self.friction_mu)
        names = set()
        for index, candidate in enumerate(self.candidates):
            candidate.validate(f"{prefix}.candidates[{index}]")
            if candidate.name in names:
                raise ConfigError(
                    f"{prefix}.candidates[{index}].name={candidate.name!r} is not unique"
                )
            names.add(candidate.name)
            p_A = np.asarray(candidate.position_m, dtype=float)
            if not 0.0 < p_A[2] <= size[2]:
                raise ConfigError(
                    f"{prefix}.candidates[{index}].position_m={candidate.position_m!r}: "
                    f"height must lie in (0, {size[2]}] m (on the wall)"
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
    # hand presses on the wall rather than hovering at it.
    press_depth_m: float = 0.01
    # Commanded normal force once in contact, in newtons (force ON the robot along n).
    force_n: float = 30.0
    # Ramp of the commanded force from 0 to force_n after contact, in seconds.
    force_ramp_s: float = 0.2
    # Measured normal force that declares contact, in newtons.
    contact_threshold_n: float = 2.0
    # Time in contact before the hand releases (0: never), in seconds.
    hold_s: float = 2.0

    def validate(self, prefix: str = "reach") -> "ReachConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        require_nonnegative(f"{prefix}.start_s", self.start_s)
        require_positive(f"{prefix}.approach_s", self.approach_s)
        require_nonnegative(f"{prefix}.press_depth_m", self.press_depth_m)
        require_nonnegative(f"{prefix}.force_n", self.force_n)
        require_nonnegative(f"{prefix}.force_ramp_s", self.force_ramp_s)
        require_positive(f"{prefix}.contact_threshold_n", self.contact_threshold_n)
        require_nonnegative(f"{prefix}.hold_s", self.hold_s)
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
    robot: RobotConfig = field(default_factory=RobotConfig)
    gait: GaitConfig = field(default_factory=GaitConfig)
    mpc: MpcConfig = field(default_factory=MpcConfig)
    push: PushConfig = field(default_factory=PushConfig)
    whole_body: WholeBodyControllerConfig = field(default_factory=WholeBodyControllerConfig)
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
    try:
        scenario = yaml_load_typed(
            schema=Scenario, filename=str(filename), child_name=scenario_name,
            defaults=Scenario(),
        )
        if scenario_name is not None and scenario.name == "unnamed":
            scenario.name = scenario_name
        scenario = yaml_load_typed(schema=Scenario, data=scenario_text, defaults=scenario)
    except (RuntimeError, KeyError, TypeError, ValueError) as error:
        raise ConfigError(f"cannot load scenario from {filename} [{scenario_name}]: {error}") \
            from None
    return scenario.validate()
