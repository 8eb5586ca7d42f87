"""Scenarios: typed configuration loaded from YAML and checked, and the shipped ones.

A :class:`Scenario` composes one dataclass per concern (robot, gait, MPC, push, whole-body
controller, the surfaces with their contact candidates, reach command, simulation). Load it in
layers with :func:`load_scenario` (a YAML file, a named child in it, an inline override),
which validates after loading (``yaml_load_typed`` accepts NaN and negative numbers).
The shipped scenarios live in ``drake_handmpc/scenarios/*.yaml``; :func:`list_scenarios`
names them.

:mod:`drake_handmpc.running.simulation` builds and runs a scenario (``build_diagram``,
``populate_diagram``, ``simulate``, ``SimulationLog``).

Frames: world W (z up, ground at z = 0). Each surface (``surfaces``, a list of typed
surfaces of :mod:`drake_handmpc.environment`: a wall, a box, a tilted panel, ...) has
its own frame, described with its kind; :class:`~drake_handmpc.environment.WallConfig`
is the paper's wall.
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

from drake_handmpc.contact_planner import ContactPlannerConfig
from drake_handmpc.core.config import (
    GaitConfig,
    HandPlannerSystemConfig,
    MpcConfig,
    PushConfig,
    RobotConfig,
    check_walking_velocity,
)
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_array,
    require_finite_scalar,
    require_nonnegative,
    require_positive,
)
from drake_handmpc.core.yaml_check import (
    check_node,
    compose_yaml,
    node_kind,
    read_scenario_file,
    resolve_string_annotations,
)
from drake_handmpc.environment import (
    Environment,
    WallConfig,
    check_surfaces_node,
    load_surfaces,
)
from drake_handmpc.environment.surface import GROUND_HALF_SIZE_M
from drake_handmpc.walking.planner import check_stage1_node, load_stage1, stage1_yaml
from drake_handmpc.whole_body.config import WholeBodyControllerConfig

START_MARGIN_M = 1.0
"""How far inside the ground's edge the robot must start, in meters."""
PLANTS = ("humanoid", "lipm")
"""What a scenario runs on: the humanoid (the 31-DoF MultibodyPlant with the whole-body
controller) or the reduced model (the LIPM point mass with a kinematic hand, see
:mod:`drake_handmpc.running.reduced_loop`). ``station.make_station`` builds either."""
REDUCED_TASKS = ("walk", "demo")
"""The tasks the reduced model runs (it has no arm to stand or reach with)."""
TASKS = ("stand", "walk", "reach", "demo")
"""What a scenario does: stand still, walk with the Stage-1 MPC, reach a wall candidate
and hold a force, or the full closed loop (built in :mod:`drake_handmpc.running.closed_loop`).
Each name is the ``kind`` of one commander in ``commanders.COMMANDERS`` (a test checks
the two lists agree; the schema does not import the builders)."""
CONTACT_MODELS = ("point", "hydroelastic_with_fallback")
DISCRETE_CONTACT_APPROXIMATIONS = ("sap", "tamsi", "similar", "lagged")


for _schema in (RobotConfig, GaitConfig, MpcConfig, PushConfig, WholeBodyControllerConfig,
                ContactPlannerConfig, HandPlannerSystemConfig):
    resolve_string_annotations(_schema)


def _vector(name: str, value, size: int) -> np.ndarray:
    return require_finite_array(name, value, (size,))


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
    # hand presses on the wall rather than hovering at it (the demo's reach uses it too).
    press_depth_m: float = 0.01
    # Commanded normal force once in contact, in newtons (force ON the robot along n; the
    # hand contact phase ramps it from the touch force over whole_body.contact_phase's
    # force_ramp_s).
    force_n: float = 30.0
    # Time in contact before the hand releases (0: never), in seconds.
    hold_s: float = 2.0

    def validate(self, prefix: str = "reach") -> "ReachConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        require_nonnegative(f"{prefix}.start_s", self.start_s)
        require_positive(f"{prefix}.approach_s", self.approach_s)
        require_nonnegative(f"{prefix}.press_depth_m", self.press_depth_m)
        require_nonnegative(f"{prefix}.force_n", self.force_n)
        require_nonnegative(f"{prefix}.hold_s", self.hold_s)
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
        config = self.plant_config
        require_positive(f"{plant}.time_step", config.time_step)
        if config.time_step > 0.01:
            raise ConfigError(f"{plant}.time_step={config.time_step!r} must be <= 0.01 s")
        if config.contact_model not in CONTACT_MODELS:
            raise ConfigError(
                f"{plant}.contact_model={config.contact_model!r} must be one of {CONTACT_MODELS}"
            )
        if config.discrete_contact_approximation not in DISCRETE_CONTACT_APPROXIMATIONS:
            raise ConfigError(
                f"{plant}.discrete_contact_approximation="
                f"{config.discrete_contact_approximation!r} must be one of "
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
        if self.log_period_s < config.time_step:
            raise ConfigError(
                f"{prefix}.log_period_s={self.log_period_s!r} must be >= plant_config.time_step="
                f"{config.time_step!r}"
            )
        require_nonnegative(f"{prefix}.hand_force_noise_std_n", self.hand_force_noise_std_n)
        _vector(f"{prefix}.hand_force_bias_n", self.hand_force_bias_n, 3)
        return self


@dataclass
class Scenario:
    """Everything one run needs; see the module docstring for the frames."""

    name: str = "unnamed"
    # One of PLANTS: "humanoid" or "lipm" (the reduced model).
    plant: str = "humanoid"
    # One of TASKS (with plant lipm: walk or demo).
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
    # Stage 1, the walking planner: a registered kind and its fields, in YAML
    # {kind: lipm_mpc, ...} (walking.planner); without kind, fields of the current kind.
    mpc: typing.Any = field(default_factory=MpcConfig)
    push: PushConfig = field(default_factory=PushConfig)
    whole_body: WholeBodyControllerConfig = field(default_factory=WholeBodyControllerConfig)
    # Stage 2, the hand contact planner; the humanoid's reach from the shoulder point to a
    # wall contact is 0.60 m (shoulder to palm 0.56 m plus the 0.04 m hand radius).
    contact_planner: ContactPlannerConfig = field(
        default_factory=lambda: ContactPlannerConfig(arm_length=0.6))
    # How the hand planner runs in the diagram: its tick, the hand's rest pose, release.
    hand_planner: HandPlannerSystemConfig = field(default_factory=HandPlannerSystemConfig)
    # The surroundings: a list of typed surfaces (drake_handmpc.environment), declared in
    # YAML as [{kind: wall, ...}, {kind: box, ...}]; empty for open ground. The default
    # is one wall with no candidates.
    surfaces: list = field(default_factory=lambda: [WallConfig()])
    reach: ReachConfig = field(default_factory=ReachConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)

    def validate(self) -> "Scenario":
        """Raises ConfigError naming the first invalid field (dotted path); returns self."""
        if not self.name:
            raise ConfigError(f"name={self.name!r} must be a non-empty string")
        if self.plant not in PLANTS:
            raise ConfigError(f"plant={self.plant!r} must be one of {PLANTS}")
        if self.task not in TASKS:
            raise ConfigError(f"task={self.task!r} must be one of {TASKS}")
        start = _vector("initial_position_m", self.initial_position_m, 2)
        if np.max(np.abs(start)) > GROUND_HALF_SIZE_M - START_MARGIN_M:
            raise ConfigError(
                f"initial_position_m={list(self.initial_position_m)!r} must lie within "
                f"{GROUND_HALF_SIZE_M - START_MARGIN_M:g} m of the origin in x and y (the "
                f"ground is {2 * GROUND_HALF_SIZE_M:g} m square)")
        require_finite_scalar("initial_yaw_rad", self.initial_yaw_rad)
        if self.plant == "lipm":
            if self.task not in REDUCED_TASKS:
                raise ConfigError(f"task={self.task!r} is not one the reduced model runs "
                                  f"(plant 'lipm': one of {REDUCED_TASKS})")
            if list(self.initial_position_m) != [0.0, 0.0] or self.initial_yaw_rad != 0.0:
                raise ConfigError(
                    f"initial_position_m={list(self.initial_position_m)!r}, initial_yaw_rad="
                    f"{self.initial_yaw_rad!r}: the reduced model starts at the origin facing "
                    "+x (plant 'lipm'); place the surfaces instead")
        _vector("walk_velocity_mps", self.walk_velocity_mps, 2)
        self.robot.validate("robot")
        self.gait.validate("gait")
        check_walking_velocity("walk_velocity_mps", self.walk_velocity_mps, self.gait)
        self.mpc.validate("mpc")
        self.push.validate("push")
        self.whole_body.validate()
        self.contact_planner.validate()
        self.hand_planner.validate("hand_planner")
        environment = self.environment().validate("surfaces")
        self.reach.validate("reach")
        self.simulation.validate("simulation")
        if self.task == "reach":
            if not environment.contact_candidates():
                raise ConfigError(
                    "task='reach' needs a surface with at least one candidate in surfaces"
                )
            target = (environment.find_candidate(self.reach.candidate) if self.reach.candidate
                      else environment.contact_candidates()[0])
            if self.reach.force_n > target.max_normal_force:
                raise ConfigError(
                    f"reach.force_n={self.reach.force_n!r} N is more than the candidate "
                    f"{target.name!r} takes (max_normal_force {target.max_normal_force!r} N)")
        time_step = self.simulation.plant_config.time_step
        if not math.isclose(self.whole_body.control_period_s, time_step, rel_tol=1e-9) and \
                self.whole_body.control_period_s < time_step:
            raise ConfigError(
                f"whole_body.control_period_s={self.whole_body.control_period_s!r} must be >= "
                f"simulation.plant_config.time_step={time_step!r}"
            )
        return self

    YAML_CUSTOM_KEYS: typing.ClassVar[dict] = {"surfaces": check_surfaces_node,
                                                "mpc": check_stage1_node}
    """Fields whose YAML a checker of their own reads (kind-tagged entries)."""

    def to_yaml(self) -> str:
        """The scenario as YAML that :func:`load_scenario` reads back (Drake's typed dump
        of each field; the surfaces as a list of ``{kind: ..., fields}``)."""
        from pydrake.common.yaml import yaml_dump, yaml_dump_typed, yaml_load

        document = {}
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if item.name == "surfaces":
                value = [{"kind": type(surface).kind,
                          **yaml_load(data=yaml_dump_typed(surface))} for surface in value]
            elif item.name == "mpc":
                value = stage1_yaml(value)
            elif dataclasses.is_dataclass(value):
                value = yaml_load(data=yaml_dump_typed(value))
            document[item.name] = value
        return yaml_dump(document)

    def environment(self) -> Environment:
        """The scenario's surfaces together (geometry, candidates, half-planes)."""
        return Environment(self.surfaces)

    def contact_candidates(self) -> list:
        """Every surface's ContactCandidate in world, in the hand planner's order."""
        return self.environment().contact_candidates()

    def reach_candidate(self):
        """The ContactCandidate the reach task targets (the first one if none is named)."""
        environment = self.environment()
        if self.reach.candidate:
            return environment.find_candidate(self.reach.candidate)
        candidates = environment.contact_candidates()
        if not candidates:
            raise ConfigError("surfaces hold no candidate: nothing to reach")
        return candidates[0]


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


def set_help(example: str, flag_fields: dict) -> str:
    """The ``--set`` help of a scenario command: ``example`` and the one rule for flags
    and ``--set`` (``flag_fields``: flag -> the dotted field it sets)."""
    fields = ", ".join(f"{flag} sets {path}" for flag, path in flag_fields.items())
    return (f"inline YAML merged over the scenario, e.g. {example!r}; a flag and --set that "
            f"set the same field are refused together ({fields})")


def add_scenario_arguments(parser, scenario_help: str, set_example: str,
                           flag_fields: dict) -> None:
    """The scenario options every scenario command takes: ``--scenario`` (a YAML file;
    ``scenario_help`` says which one runs without it), ``--scenario-name`` and ``--set``
    (into ``args.overrides``; :func:`set_help` with ``set_example`` and ``flag_fields``)."""
    parser.add_argument("--scenario", type=Path, default=None, help=scenario_help)
    parser.add_argument("--scenario-name", default=None,
                        help="top-level key in --scenario (default: the file is one "
                             "scenario); without --scenario, the shipped scenario of that name")
    parser.add_argument("--set", dest="overrides", default="{}",
                        help=set_help(set_example, flag_fields))


def check_flags_against_set(overrides: str, flags: dict) -> None:
    """Refuses a flag and ``--set`` that name the same scenario field: one rule for every
    command, so no value silently beats another.

    Args:
        overrides: the ``--set`` text (already checked by :func:`check_scenario_arguments`).
        flags: flag -> (dotted field path, the flag's value or None when not given).
    Raises:
        ConfigError naming both, e.g. ``--duration 1.0 and --set both set
        simulation.duration_s``.
    """
    import yaml

    document = yaml.safe_load(overrides) or {}
    for flag, (path, value) in flags.items():
        if value is None or value is False:
            continue
        node = document
        for key in path.split("."):
            if not isinstance(node, dict) or key not in node:
                break
            node = node[key]
        else:
            shown = flag if value is True else f"{flag} {value!r}"
            raise ConfigError(
                f"{shown} and --set both set {path} (--set gives {node!r}); give the "
                "value once, by the flag or by --set")


def check_scenario_task(scenario: "Scenario", task: str, command: str, scenario_file,
                        scenario_name) -> None:
    """Refuses a scenario whose task is not the command's (``stand --scenario-name reach``
    would otherwise run the reach scenario as a stand task), naming where it came from."""
    if scenario.task == task:
        return
    where = (f"--scenario {str(scenario_file)!r}" if scenario_file is not None
             else f"--scenario-name {scenario_name!r}" if scenario_name is not None
             else f"scenario {scenario.name!r}")
    if scenario_name is not None and scenario_file is not None:
        where += f" --scenario-name {scenario_name!r}"
    raise ConfigError(f"{where} has task={scenario.task!r}; {command} runs task {task!r} "
                      f"scenarios (set task: {task} in the scenario, or run it with the "
                      "command of its task)")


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
    from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed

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
    text = read_scenario_file(filename)
    check_scenario_yaml(text, str(filename), scenario_name)
    check_scenario_yaml(scenario_text, "scenario_text")
    # The surfaces are a list of kinds, which yaml_load_typed cannot tell apart: they are
    # read apart (load_surfaces) and the rest of the mapping goes through the typed loader.
    try:
        fields, surfaces, stage1 = _split_custom(yaml_load(data=text), scenario_name)
        scenario = yaml_load_typed(schema=Scenario, data=yaml_dump(fields),
                                   defaults=Scenario())
    except errors as error:
        raise ConfigError(
            f"cannot load scenario {scenario_name!r} from {filename}: "
            f"{type(error).__name__}: {error}") from None
    if surfaces is not None:
        scenario.surfaces = load_surfaces(surfaces, f"{filename}: surfaces")
    if stage1 is not None:
        scenario.mpc = load_stage1(stage1, scenario.mpc, f"{filename}: mpc")
    if scenario_name is not None and scenario.name == "unnamed":
        scenario.name = scenario_name
    try:
        fields, surfaces, stage1 = _split_custom(yaml_load(data=scenario_text), None)
        scenario = yaml_load_typed(schema=Scenario, data=yaml_dump(fields), defaults=scenario)
    except errors as error:
        raise ConfigError(
            f"cannot apply scenario_text={scenario_text!r}: {type(error).__name__}: {error}"
        ) from None
    if surfaces is not None:  # a list replaces the list, as the typed loader does
        scenario.surfaces = load_surfaces(surfaces, "scenario_text: surfaces")
    if stage1 is not None:
        scenario.mpc = load_stage1(stage1, scenario.mpc, "scenario_text: mpc")
    return scenario.validate()


def _split_custom(document, scenario_name):
    """(the scenario mapping without ``surfaces`` and ``mpc``, its ``surfaces`` list or
    None, its ``mpc`` mapping or None) of a loaded YAML document (its child
    ``scenario_name`` if given): the kind-tagged entries the typed loader cannot read."""
    mapping = document[scenario_name] if scenario_name is not None else document
    mapping = dict(mapping or {})
    return mapping, mapping.pop("surfaces", None), mapping.pop("mpc", None)
