"""Scenarios: typed configuration loaded from YAML and checked, and the shipped ones.

A :class:`Scenario` composes one dataclass per concern (robot, gait, MPC, push, whole-body
controller, wall with its contact candidates, reach command, simulation). Load it in
layers with :func:`load_scenario` (a YAML file, a named child in it, an inline override),
which validates after loading (``yaml_load_typed`` accepts NaN and negative numbers).
The shipped scenarios live in ``drake_handmpc/scenarios/*.yaml``; :func:`list_scenarios`
names them.

:mod:`drake_handmpc.simulation` builds and runs a scenario (``build_diagram``,
``populate_diagram``, ``simulate`` and ``SimulationLog`` stay importable from here).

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
from pydrake.multibody.plant import MultibodyPlantConfig

from drake_handmpc.config import GaitConfig, MpcConfig, PushConfig, RobotConfig
from drake_handmpc.contact_planner import ContactPlannerConfig
from drake_handmpc.errors import ConfigError
from drake_handmpc.stacks import HandPlannerSystemConfig
from drake_handmpc.validation import (
    require_finite_array,
    require_finite_scalar,
    require_nonnegative,
    require_positive,
)
from drake_handmpc.whole_body.config import WholeBodyControllerConfig
from drake_handmpc.yaml_check import (
    _YAML_TAG,  # noqa: F401  (older callers)
    check_node,
    compose_yaml,
    node_kind,
    read_scenario_file,
    resolve_string_annotations,
)

TASKS = ("stand", "walk", "reach", "demo")
"""What a scenario does: stand still, walk with the Stage-1 MPC, reach a wall candidate
and hold a force, or the full closed loop (built in :mod:`drake_handmpc.closed_loop`)."""
CONTACT_MODELS = ("point", "hydroelastic_with_fallback")
DISCRETE_CONTACT_APPROXIMATIONS = ("sap", "tamsi", "similar", "lagged")


for _schema in (RobotConfig, GaitConfig, MpcConfig, PushConfig, WholeBodyControllerConfig,
                ContactPlannerConfig, HandPlannerSystemConfig):
    resolve_string_annotations(_schema)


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


@dataclass(eq=False)
class SimulationConfig:
    """Plant, contact model, duration, seed and the wrist force sensor's error model."""

    # Drake's own plant settings: time_step (s; the plant's and the controller log's
    # step), contact_model ("point" or "hydroelastic_with_fallback"),
    # discrete_contact_approximation ("sap": implicit joint damping, robust; "tamsi",
    # "similar", "lagged"), and the rest of MultibodyPlantConfig at Drake's defaults.
    plant_config: MultibodyPlantConfig = field(default_factory=lambda: MultibodyPlantConfig(
        time_step=0.001, contact_model="point", discrete_contact_approximation="sap"))
    # Simulated duration, in seconds.
    duration_s: float = 2.0
    # Seed of every random draw (sensor noise), an integer.
    random_seed: int = 0
    # Coulomb friction of the ground, dimensionless.
    ground_friction_mu: float = 1.0
    # Period of the logged signals, in seconds (the plant runs at plant_config.time_step).
    log_period_s: float = 0.01
    # Wrist force sensor: white Gaussian noise standard deviation per axis, in newtons,
    # and a constant bias (3,) in world, in newtons.
    hand_force_noise_std_n: float = 0.0
    hand_force_bias_n: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    MOVED_FIELDS: typing.ClassVar[dict] = {
        "time_step_s": "plant_config.time_step",
        "contact_model": "plant_config.contact_model",
        "discrete_contact_approximation": "plant_config.discrete_contact_approximation",
    }
    """Keys of older scenario files -> where they live now (the YAML check says so)."""

    @property
    def time_step_s(self) -> float:
        """The plant's time step, in seconds (``plant_config.time_step``)."""
        return self.plant_config.time_step

    @property
    def contact_model(self) -> str:
        """``plant_config.contact_model``."""
        return self.plant_config.contact_model

    @property
    def discrete_contact_approximation(self) -> str:
        """``plant_config.discrete_contact_approximation``."""
        return self.plant_config.discrete_contact_approximation

    def __eq__(self, other) -> bool:
        # Drake's config struct has no ==: compare it field by field.
        if not isinstance(other, SimulationConfig):
            return NotImplemented
        mine, theirs = self.plant_config, other.plant_config
        return all(getattr(mine, item.name) == getattr(theirs, item.name)
                   for item in MultibodyPlantConfig.__fields__) and all(
            getattr(self, item.name) == getattr(other, item.name)
            for item in dataclasses.fields(self) if item.name != "plant_config")

    def validate(self, prefix: str = "simulation") -> "SimulationConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        plant = f"{prefix}.plant_config"
        require_positive(f"{plant}.time_step", self.time_step_s)
        if self.time_step_s > 0.01:
            raise ConfigError(f"{plant}.time_step={self.time_step_s!r} must be <= 0.01 s")
        if self.contact_model not in CONTACT_MODELS:
            raise ConfigError(
                f"{plant}.contact_model={self.contact_model!r} must be one of {CONTACT_MODELS}"
            )
        if self.discrete_contact_approximation not in DISCRETE_CONTACT_APPROXIMATIONS:
            raise ConfigError(
                f"{plant}.discrete_contact_approximation="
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
                f"{prefix}.log_period_s={self.log_period_s!r} must be >= plant_config.time_step="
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
    # The robot as the LIPM (Stage 1, Stage 2) sees it: mass, CoM height, feet.
    robot: RobotConfig = field(default_factory=RobotConfig)
    # True: read the LIPM model from the humanoid plant instead (humanoid.lipm_model: its
    # total mass, its CoM height in the nominal stance, its sole corners); `robot` is then
    # not used.
    robot_from_plant: bool = False
    gait: GaitConfig = field(default_factory=GaitConfig)
    mpc: MpcConfig = field(default_factory=MpcConfig)
    push: PushConfig = field(default_factory=PushConfig)
    whole_body: WholeBodyControllerConfig = field(default_factory=WholeBodyControllerConfig)
    # Stage 2, the hand contact planner; the humanoid's reach from the shoulder point to a
    # wall contact is 0.60 m (shoulder to palm 0.56 m plus the 0.04 m hand radius).
    contact_planner: ContactPlannerConfig = field(
        default_factory=lambda: ContactPlannerConfig(arm_length=0.6))
    # How the hand planner runs in the diagram: its tick, the hand's rest pose, release.
    hand_planner: HandPlannerSystemConfig = field(default_factory=HandPlannerSystemConfig)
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
        self.hand_planner.validate("hand_planner")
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
                f"simulation.plant_config.time_step={self.simulation.time_step_s!r}"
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


def check_scenario_yaml(text: str, where: str, scenario_name: str | None = None) -> None:
    """Raises ConfigError (naming ``where``, the field path, the expected type and, for a
    file, the line) unless ``text`` loads as a Scenario: a mapping of Scenario fields, or
    with ``scenario_name`` a mapping whose key ``scenario_name`` is one."""
    import yaml

    root = compose_yaml(text, where)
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
                              f"{node_kind(root) if root is not None else 'nothing'}")
        children = {key.value: value for key, value in root.value}
        if scenario_name not in children:
            raise ConfigError(f"--scenario-name {scenario_name!r} is not in {where}; known: "
                              f"{sorted(children)}")
        root = children[scenario_name]
    check_node(root, Scenario, "", where)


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
        check_scenario_yaml(read_scenario_file(scenario_file), str(scenario_file),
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
    check_scenario_yaml(read_scenario_file(filename), str(filename), scenario_name)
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
# The environment's geometry and materials (the humanoid station adds them to its plant).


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


_MOVED = {
    "simulation": ("DiagramHandles", "SIMULATION_LOG_TABLE", "NO_FALL", "SimulationLog",
                   "build_diagram", "populate_diagram", "simulate"),
    "station": ("add_scenario_plant",),
}
"""Names that lived here and moved (module under drake_handmpc -> names); they stay
importable from this module."""


def __getattr__(name: str):
    """The moved names of ``_MOVED``, imported on first access (PEP 562)."""
    import importlib

    for module, names in _MOVED.items():
        if name in names:
            return getattr(importlib.import_module(f"drake_handmpc.{module}"), name)
    raise AttributeError(f"module 'drake_handmpc.scenario' has no attribute {name!r}")
