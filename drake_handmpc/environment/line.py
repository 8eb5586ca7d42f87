"""The no-step line: a line on the ground the footsteps keep to one side of, with no body,
no geometry and no hand-contact candidate (a curb, a keep-out zone, a wall the hand may
not use).

The footstep centres p satisfy ``n . p >= offset_m`` with ``n = normal_xy`` (world xy;
any non-zero length, used as given). It gives no body half-plane: the reduced model's
CoM may cross it.
"""

# No `from __future__ import annotations`: yaml_load_typed reads the dataclass field types
# at run time and cannot evaluate string annotations.
import math
import typing
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_finite_array, require_finite_scalar
from drake_handmpc.environment.surface import register_surface

MAX_LINE_OFFSET_M = 100.0
"""The farthest a no-step line may lie from the world origin, in meters."""


@register_surface
@dataclass
class NoStepLineConfig:
    """Footstep centres keep ``normal_xy . p >= offset_m`` (world xy, m)."""

    kind: typing.ClassVar[str] = "no_step_line"
    name: str = "no_step_line"
    # The side the feet stay on (x, y in world), any non-zero length.
    normal_xy: list[float] = field(default_factory=lambda: [0.0, -1.0])
    # The line's offset along the normal, in meters (see the class docstring).
    offset_m: float = -1.0
    # The line has no surface for the hand; the field exists because every surface has one.
    friction_mu: float = 1.0

    def validate(self, prefix: str = "no_step_line") -> "NoStepLineConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"{prefix}.name={self.name!r} must be a non-empty string")
        normal = require_finite_array(f"{prefix}.normal_xy", self.normal_xy, (2,))
        if math.hypot(*normal) < 1e-9:
            raise ConfigError(f"{prefix}.normal_xy={self.normal_xy!r} must be non-zero")
        offset = require_finite_scalar(f"{prefix}.offset_m", self.offset_m)
        if abs(offset) > MAX_LINE_OFFSET_M * math.hypot(*normal):
            raise ConfigError(f"{prefix}.offset_m={self.offset_m!r}: the line must lie within "
                              f"{MAX_LINE_OFFSET_M:g} m of the origin")
        return self

    def add_to_plant(self, plant, hand_friction_mu: float) -> None:
        """Nothing: the line has no body."""

    def contact_candidates(self) -> list:
        return []

    def no_step_half_planes(self) -> list:
        from drake_handmpc.walking.plan import NoStepHalfPlane

        return [NoStepHalfPlane(normal_xy=(float(self.normal_xy[0]), float(self.normal_xy[1])),
                                offset_m=float(self.offset_m))]

    def body_half_planes(self) -> list:
        return []

    def visual_boxes(self) -> list:
        return []

    def face_W(self) -> tuple[np.ndarray, np.ndarray]:
        """(the line's point nearest the origin, its unit normal), z = 0."""
        normal = np.array([*self.normal_xy, 0.0], dtype=float)
        length = float(np.linalg.norm(normal))
        return normal * (float(self.offset_m) / length ** 2), normal / length
