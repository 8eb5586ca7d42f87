"""The robot's surroundings: typed surfaces a scenario declares (a wall, a box, a tilted
panel, or a kind of your own), each adding its geometry to the plant and yielding its
hand-contact candidates, its footstep half-planes and its body half-planes.

A new surface kind is one dataclass with a ``kind`` name, decorated with
:func:`register_surface`, that implements :class:`Surface`; a scenario then writes
``surfaces: [{kind: <kind>, ...}]``. See :mod:`.wall` for the paper's wall.

May import: core, walking (the footstep half-planes a surface yields).
"""

from drake_handmpc.environment.box import BoxConfig
from drake_handmpc.environment.environment import (
    Environment,
    check_surfaces_node,
    load_surfaces,
    only_surface,
)
from drake_handmpc.environment.line import NoStepLineConfig
from drake_handmpc.environment.panel import FacePointConfig, PanelConfig
from drake_handmpc.environment.surface import (
    Surface,
    SurfaceBox,
    add_ground,
    add_welded_body,
    candidate_markers,
    face_half_plane,
    register_surface,
    rigid_properties,
    surface_class,
    surface_friction,
    surface_kinds,
    yaw_rotation,
)
from drake_handmpc.environment.wall import CandidateConfig, WallConfig, place_wall

__all__ = [
    "BoxConfig", "CandidateConfig", "Environment", "FacePointConfig",
    "NoStepLineConfig", "PanelConfig", "Surface", "SurfaceBox", "WallConfig", "add_ground",
    "add_welded_body",
    "candidate_markers", "check_surfaces_node", "face_half_plane", "load_surfaces",
    "only_surface", "place_wall", "register_surface", "rigid_properties", "surface_class",
    "surface_friction", "surface_kinds", "yaw_rotation",
]
