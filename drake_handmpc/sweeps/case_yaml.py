"""The YAML texts a push case carries: its Stage-1 fields (``stage1``) and its
``whole_body`` / ``hand`` overrides (``overrides``), checked once per text against the
shipped scenario each plant's cases start from, and merged into one scenario override.
"""

from __future__ import annotations

import functools

from drake_handmpc.core.errors import ConfigError

CASE_SCENARIOS = {"humanoid": "default", "lipm": "lipm_push"}
"""The shipped scenario each plant's cases start from (both: a wall, a hand, a push)."""


def check_stage1(text: str) -> None:
    """Checks a case's ``stage1`` YAML: a mapping with ``mpc`` (a Stage-1 entry, kind-tagged
    or fields of the scenario's kind, see ``walking.planner``) and/or ``contact_planner``
    fields, merged on the scenario of each plant (``sweeps.push.case_scenario``).

    Raises:
        ConfigError: not such a mapping, or a field or value the scenario refuses (named).
    """
    if not isinstance(text, str):
        raise ConfigError(f"case.stage1={text!r} must be a mapping with 'mpc' and/or "
                          "'contact_planner' mappings")
    _check_stage1_text(text)


@functools.lru_cache(maxsize=64)
def _check_stage1_text(text: str) -> None:
    """:func:`check_stage1` of a YAML text, once per text: a case is validated at every
    run of its bisection, and loading both plants' scenarios takes about 0.1 s."""
    from drake_handmpc.scenarios.scenario import load_scenario

    data = _mapping_of_mappings(text, "case.stage1", "'mpc' and/or 'contact_planner'")
    if not set(data) <= {"mpc", "contact_planner"}:
        raise ConfigError(f"case.stage1={text!r} must be a mapping with 'mpc' and/or "
                          "'contact_planner' mappings")
    for plant, name in CASE_SCENARIOS.items():
        try:
            load_scenario(None, name, scenario_text=text)
        except ConfigError as error:
            raise ConfigError(f"case.stage1={text!r} ({plant}): {error}") from None


OVERRIDE_GROUPS = ("whole_body", "hand")
"""The scenario groups a case's ``overrides`` may set (the sweep sets push, surfaces, gait
and simulation per case; Stage 1's fields are the case's ``stage1``)."""


def check_overrides(text: str, plant: str) -> None:
    """Checks a case's ``overrides`` YAML: a mapping of ``OVERRIDE_GROUPS`` mappings whose
    fields the plant's scenario accepts.

    Raises:
        ConfigError: not such a mapping, another group, a field or value the scenario
            refuses (named), or on the reduced model ``whole_body`` or
            ``hand.contact_phase`` (it has neither).
    """
    if not isinstance(text, str):
        raise ConfigError(f"case.overrides={text!r} must be a mapping with {OVERRIDE_GROUPS} "
                          "mappings")
    _check_overrides_text(text, plant)


@functools.lru_cache(maxsize=64)
def _check_overrides_text(text: str, plant: str) -> None:
    from drake_handmpc.scenarios.scenario import load_scenario

    data = _mapping_of_mappings(text, "case.overrides", str(OVERRIDE_GROUPS))
    others = sorted(set(data) - set(OVERRIDE_GROUPS))
    if others:
        raise ConfigError(f"case.overrides={text!r}: {others} cannot be set here; it takes "
                          f"{OVERRIDE_GROUPS} fields (mpc and contact_planner: the case's "
                          "stage1; push, surfaces, gait and simulation are set per case)")
    if plant == "lipm" and ("whole_body" in data or "contact_phase" in data.get("hand", {})):
        raise ConfigError(f"case.overrides={text!r}: the reduced model has no whole-body "
                          "controller and no contact phase (whole_body and "
                          "hand.contact_phase are the humanoid's)")
    if not data:
        return
    try:
        load_scenario(None, CASE_SCENARIOS[plant], scenario_text=text)
    except ConfigError as error:
        raise ConfigError(f"case.overrides={text!r}: {error}") from None


def _mapping_of_mappings(text: str, name: str, groups: str) -> dict:
    """``text`` parsed (bounded first: depth, expansion, duplicate keys) and checked to be
    a mapping of mappings; ConfigError naming ``name`` and the ``groups`` it takes."""
    import yaml

    from drake_handmpc.core.yaml_check import compose_yaml

    try:
        compose_yaml(text, name)
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"{name}={text!r} is not YAML: {error}") from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ConfigError(f"{name}={text!r} must be a mapping with {groups} mappings")
    return data


def merged_text(stage1_text: str, overrides_text: str) -> str:
    """One scenario override: the Stage-1 mapping with the case's overrides beside it."""
    import yaml

    overrides = yaml.safe_load(overrides_text) or {}
    if not overrides:
        return stage1_text
    data = yaml.safe_load(stage1_text) or {}
    data.update(overrides)
    return yaml.safe_dump(data, default_flow_style=True).strip()
