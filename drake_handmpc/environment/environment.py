"""The environment: the scenario's surfaces together, and how they load from YAML.

A scenario declares ``surfaces:`` as a list of mappings, each with a ``kind`` (a
registered surface kind, see :func:`~drake_handmpc.environment.surface.surface_kinds`)
and that kind's fields::

    surfaces:
      - {kind: wall, position_m: [0.0, -0.65], candidates: [{name: mid, position_m: [0, 0, 1.1]}]}
      - {kind: box, name: crate, position_m: [1.0, -0.6, 0.0]}

:class:`Environment` puts them together: the plant geometry of all of them, their
candidates in one list (in declaration order, the order the hand planner indexes them),
their footstep and body half-planes.
"""

from __future__ import annotations

from collections.abc import Sequence

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.environment.surface import Surface, surface_class

DEFAULT_HAND_FRICTION_MU = 1.0
"""The hands' friction coefficient when the scenario has no surface, dimensionless."""


class Environment:
    """The surfaces of one scenario (read-only view; the scenario owns the configs).

    Args:
        surfaces: surface configs (any registered kind), validated by :meth:`validate`.
    """

    def __init__(self, surfaces: Sequence[Surface] = ()):
        self._surfaces = tuple(surfaces)

    @property
    def surfaces(self) -> tuple:
        return self._surfaces

    def __len__(self) -> int:
        return len(self._surfaces)

    def validate(self, prefix: str = "surfaces") -> Environment:
        """Validates each surface (``surfaces[i]``), refuses objects that are not a
        registered surface, duplicate surface names and candidate names shared between
        surfaces (the planner names the chosen contact by them); returns self."""
        names: dict[str, int] = {}
        candidates: dict[str, int] = {}
        for index, surface in enumerate(self._surfaces):
            where = f"{prefix}[{index}]"
            kind = getattr(type(surface), "kind", None)
            if not isinstance(surface, Surface) or surface_class(kind, f"{where}.kind") is not \
                    type(surface):
                raise ConfigError(f"{where}={surface!r} is not a registered surface")
            surface.validate(where)
            if surface.name in names:
                raise ConfigError(f"{where}.name={surface.name!r} is already the name of "
                                  f"{prefix}[{names[surface.name]}]; names must be unique")
            names[surface.name] = index
            for candidate in surface.contact_candidates():
                if candidate.name in candidates:
                    raise ConfigError(
                        f"{where} candidate name {candidate.name!r} is already used on "
                        f"{prefix}[{candidates[candidate.name]}]; candidate names must be "
                        "unique across the surfaces")
                candidates[candidate.name] = index
        return self

    @property
    def hand_friction_mu(self) -> float:
        """The coefficient the hands carry: the first surface's ``friction_mu`` (every
        other surface's material is set so that its pair with the hand combines to its
        own coefficient)."""
        if not self._surfaces:
            return DEFAULT_HAND_FRICTION_MU
        return float(self._surfaces[0].friction_mu)

    def add_to_plant(self, plant) -> None:
        """Adds every surface's body and geometry to an unfinalized plant."""
        hand_mu = self.hand_friction_mu
        for surface in self._surfaces:
            surface.add_to_plant(plant, hand_mu)

    def contact_candidates(self) -> list:
        """Every surface's ContactCandidates, in declaration order."""
        return [c for surface in self._surfaces for c in surface.contact_candidates()]

    def candidate_names(self) -> list[str]:
        return [c.name for c in self.contact_candidates()]

    def find_candidate(self, name: str):
        """The ContactCandidate called ``name``; ConfigError listing the known names."""
        for candidate in self.contact_candidates():
            if candidate.name == name:
                return candidate
        raise ConfigError(f"candidate {name!r} is on no surface; known: "
                          f"{self.candidate_names()}")

    def no_step_half_planes(self) -> list:
        """Every surface's footstep half-planes."""
        return [h for surface in self._surfaces for h in surface.no_step_half_planes()]

    def body_half_planes(self) -> list:
        """Every surface's CoM half-planes (the reduced model's trunk contact)."""
        return [h for surface in self._surfaces for h in surface.body_half_planes()]

    def visual_boxes(self) -> list:
        """Every surface's geometry as world boxes, for drawings."""
        return [box for surface in self._surfaces for box in surface.visual_boxes()]

    def faces_W(self) -> list:
        """(p_WF, n_W) of every surface's robot-facing face."""
        return [surface.face_W() for surface in self._surfaces]


# ---------------------------------------------------------------------------------------
# YAML: a list of {kind: ..., fields...} mappings.

def check_surfaces_node(node, path: str, where: str, check_node) -> None:
    """Raises ConfigError unless the YAML ``node`` is a list of surface mappings, each
    with a known ``kind`` and that kind's fields (``check_node`` checks the fields)."""
    import yaml

    def at(item) -> str:
        return where if where.startswith("--") else f"{where} line {item.start_mark.line + 1}"

    if not isinstance(node, yaml.SequenceNode):
        raise ConfigError(f"{at(node)}: {path} must be a list of surfaces such as "
                          "[{kind: wall, ...}]")
    for index, item in enumerate(node.value):
        item_path = f"{path}[{index}]"
        if not isinstance(item, yaml.MappingNode):
            raise ConfigError(f"{at(item)}: {item_path} must be a mapping with a 'kind'")
        kinds = [value for key, value in item.value if key.value == "kind"]
        if not kinds:
            raise ConfigError(f"{at(item)}: {item_path} has no 'kind'; write e.g. "
                              f"{{kind: wall, ...}}")
        cls = surface_class(kinds[0].value, f"{at(item)}: {item_path}.kind")
        fields = yaml.MappingNode(item.tag, [(k, v) for k, v in item.value
                                             if k.value != "kind"])
        fields.start_mark = item.start_mark
        check_node(fields, cls, item_path, where)


def load_surfaces(entries, where: str = "surfaces") -> list:
    """Surface configs from a list of plain mappings (as ``yaml_load`` reads them), each
    with a ``kind``; every field typed by the kind's schema (``yaml_load_typed``)."""
    from pydrake.common.yaml import yaml_dump, yaml_load_typed

    if not isinstance(entries, list):
        raise ConfigError(f"{where}={entries!r} must be a list of surfaces")
    surfaces = []
    for index, entry in enumerate(entries):
        if not isinstance(entry, dict) or "kind" not in entry:
            raise ConfigError(f"{where}[{index}]={entry!r} must be a mapping with a 'kind'")
        fields = {key: value for key, value in entry.items() if key != "kind"}
        cls = surface_class(entry["kind"], f"{where}[{index}].kind")
        try:
            surfaces.append(yaml_load_typed(schema=cls, data=yaml_dump(fields),
                                            defaults=cls()))
        except (RuntimeError, KeyError, TypeError, ValueError, AssertionError) as error:
            raise ConfigError(f"{where}[{index}] ({entry['kind']}): cannot load: "
                              f"{type(error).__name__}: {error}") from None
    return surfaces


def only_surface(surfaces, kind: str, where: str = "surfaces"):
    """The one surface of ``kind`` in ``surfaces``; ConfigError if there is none or more
    than one (for code that moves, say, the one wall of a scenario)."""
    found = [s for s in surfaces if getattr(type(s), "kind", None) == kind]
    if len(found) != 1:
        raise ConfigError(f"{where} must hold exactly one {kind!r} surface, got "
                          f"{[getattr(type(s), 'kind', '?') for s in surfaces]}")
    return found[0]
