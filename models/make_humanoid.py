"""Writes ``humanoid.sdf`` and ``humanoid.urdf``: the 31-DoF, 62.5 kg humanoid of
drake_handmpc, from one description.

The SDF is what the simulation parses (geometry, contact, actuators). The URDF holds the
same rigid-body tree (links, inertias, joints, limits, damping, the named frames as
massless links on fixed joints) for the whole-body controller's own dynamics model
(Pinocchio); it has no geometry, and the rotor inertias, which URDF cannot state, are
read from the plant. Run ``python models/make_humanoid.py`` after changing a dimension
or a mass. Every
inertia is that of the solid primitive (box, cylinder, sphere) of the link's mass, so
it is physically valid by construction; the torso mass absorbs the rounding so the
total is exactly ``TOTAL_MASS_KG``.

All link frames are aligned with the pelvis frame at q = 0 (standing straight, arms
hanging); each child frame sits at its joint. Pitch joints turn about +y, roll joints
about +x, yaw joints about +z: a positive hip pitch swings the leg backward, a positive
knee angle flexes the knee, a negative elbow angle flexes the elbow forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

TOTAL_MASS_KG = 62.5
JOINT_DAMPING_NMS = 0.1  # in N m s / rad, small on purpose: the controller does the work.

# Leg geometry, in meters.
HIP_LATERAL_M = 0.10
HIP_YAW_DROP_M = 0.06
HIP_ROLL_DROP_M = 0.04
THIGH_LENGTH_M = 0.34
SHIN_LENGTH_M = 0.34
ANKLE_HEIGHT_M = 0.07  # ankle pitch/roll axes above the sole.
FOOT_LENGTH_M = 0.22
FOOT_WIDTH_M = 0.12
FOOT_FORWARD_OFFSET_M = 0.03  # sole centre ahead of the ankle axis.
CORNER_RADIUS_M = 0.005
# Upper body, in meters.
WAIST_HEIGHT_M = 0.08
SHOULDER_LATERAL_M = 0.19
SHOULDER_HEIGHT_M = 0.33  # above the waist roll axis.
UPPER_ARM_LENGTH_M = 0.26
FOREARM_LENGTH_M = 0.24
HAND_OFFSET_M = 0.06  # hand sphere centre below the wrist axes.
HAND_RADIUS_M = 0.04
NECK_HEIGHT_M = 0.40


@dataclass
class Joint:
    name: str
    axis: tuple[float, float, float]
    lower: float  # in radians
    upper: float  # in radians
    effort: float  # in N m
    velocity: float  # in rad / s
    rotor_inertia: float  # reflected motor inertia, in kg m^2


@dataclass
class Link:
    name: str
    parent: str | None
    xyz_in_parent: tuple[float, float, float]  # child (joint) frame origin in the parent frame.
    joint: Joint | None
    mass: float  # in kilograms
    com: tuple[float, float, float]  # in the link frame, in meters.
    # ("box", (lx, ly, lz)) | ("cylinder", (radius, length)) | ("sphere", (radius,))
    shape: tuple[str, tuple[float, ...]]
    visual_xyz: tuple[float, float, float] | None = None  # defaults to com
    collision: bool = False  # the shape doubles as fall-detection collision geometry.
    color: tuple[float, float, float] = (0.7, 0.7, 0.75)
    extra: list[str] = field(default_factory=list)


def _inertia(mass: float, shape) -> tuple[float, float, float]:
    kind, dims = shape
    if kind == "box":
        lx, ly, lz = dims
        return (
            mass * (ly**2 + lz**2) / 12.0,
            mass * (lx**2 + lz**2) / 12.0,
            mass * (lx**2 + ly**2) / 12.0,
        )
    if kind == "cylinder":
        radius, length = dims
        side = mass * (3.0 * radius**2 + length**2) / 12.0
        return side, side, 0.5 * mass * radius**2
    if kind == "sphere":
        (radius,) = dims
        value = 0.4 * mass * radius**2
        return value, value, value
    raise ValueError(kind)


def _geometry(shape) -> str:
    kind, dims = shape
    if kind == "box":
        return f"<box><size>{dims[0]} {dims[1]} {dims[2]}</size></box>"
    if kind == "cylinder":
        return f"<cylinder><radius>{dims[0]}</radius><length>{dims[1]}</length></cylinder>"
    return f"<sphere><radius>{dims[0]}</radius></sphere>"


def _xyz(values) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _links() -> list[Link]:
    links = [
        Link("pelvis", None, (0, 0, 0), None, 9.0, (0, 0, 0.0), ("box", (0.18, 0.26, 0.14)),
             collision=True, color=(0.3, 0.3, 0.35)),
    ]
    leg = 200.0
    for side, sign in (("left", 1.0), ("right", -1.0)):
        p = side + "_"
        # Roll limits: the leg swings outward further than inward.
        roll_lo, roll_hi = (-0.3, 0.5) if sign > 0 else (-0.5, 0.3)
        links += [
            Link(p + "hip_yaw_link", "pelvis", (0, sign * HIP_LATERAL_M, -HIP_YAW_DROP_M),
                 Joint(p + "hip_yaw", (0, 0, 1), -0.6, 0.6, 150.0, 10.0, 0.05),
                 0.8, (0, 0, -0.02), ("cylinder", (0.04, 0.05))),
            Link(p + "hip_roll_link", p + "hip_yaw_link", (0, 0, -HIP_ROLL_DROP_M),
                 Joint(p + "hip_roll", (1, 0, 0), roll_lo, roll_hi, leg, 10.0, 0.05),
                 1.0, (0, 0, 0), ("box", (0.08, 0.06, 0.06))),
            Link(p + "thigh", p + "hip_roll_link", (0, 0, 0),
                 Joint(p + "hip_pitch", (0, 1, 0), -1.8, 0.6, leg, 10.0, 0.05),
                 6.0, (0, 0, -0.15), ("cylinder", (0.06, THIGH_LENGTH_M)),
                 visual_xyz=(0, 0, -THIGH_LENGTH_M / 2), collision=True),
            Link(p + "shin", p + "thigh", (0, 0, -THIGH_LENGTH_M),
                 Joint(p + "knee", (0, 1, 0), -0.05, 2.4, 300.0, 12.0, 0.05),
                 3.5, (0, 0, -0.15), ("cylinder", (0.045, SHIN_LENGTH_M)),
                 visual_xyz=(0, 0, -SHIN_LENGTH_M / 2), collision=True),
            Link(p + "ankle_link", p + "shin", (0, 0, -SHIN_LENGTH_M),
                 Joint(p + "ankle_pitch", (0, 1, 0), -1.0, 0.8, 150.0, 10.0, 0.03),
                 0.4, (0, 0, 0), ("box", (0.05, 0.05, 0.04))),
        ]
        foot = Link(
            p + "foot", p + "ankle_link", (0, 0, 0),
            Joint(p + "ankle_roll", (1, 0, 0), -0.5, 0.5, 150.0, 10.0, 0.03),
            1.2, (FOOT_FORWARD_OFFSET_M, 0, -0.045),
            ("box", (FOOT_LENGTH_M, FOOT_WIDTH_M, 0.05)), color=(0.2, 0.2, 0.2))
        links.append(foot)
    links += [
        Link("waist_yaw_link", "pelvis", (0, 0, WAIST_HEIGHT_M),
             Joint("waist_yaw", (0, 0, 1), -1.0, 1.0, 150.0, 8.0, 0.05),
             0.8, (0, 0, 0.02), ("cylinder", (0.05, 0.04))),
        Link("waist_pitch_link", "waist_yaw_link", (0, 0, 0.04),
             Joint("waist_pitch", (0, 1, 0), -0.5, 0.8, 150.0, 8.0, 0.05),
             0.8, (0, 0, 0), ("box", (0.06, 0.1, 0.06))),
        Link("torso", "waist_pitch_link", (0, 0, 0),
             Joint("waist_roll", (1, 0, 0), -0.5, 0.5, 150.0, 8.0, 0.05),
             12.0, (0, 0, 0.2), ("box", (0.2, 0.3, 0.36)), collision=True,
             color=(0.35, 0.45, 0.7)),
        Link("neck_link", "torso", (0, 0, NECK_HEIGHT_M),
             Joint("neck_yaw", (0, 0, 1), -1.2, 1.2, 20.0, 8.0, 0.01),
             0.4, (0, 0, 0.02), ("cylinder", (0.03, 0.05))),
        Link("head", "neck_link", (0, 0, 0.05),
             Joint("neck_pitch", (0, 1, 0), -0.6, 0.8, 20.0, 8.0, 0.01),
             3.5, (0, 0, 0.1), ("sphere", (0.1,)), collision=True, color=(0.8, 0.8, 0.8)),
    ]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        p = side + "_"
        # Outward roll is positive for the left arm, negative for the right one.
        roll_lo, roll_hi = (-0.3, 2.8) if sign > 0 else (-2.8, 0.3)
        links += [
            Link(p + "shoulder_pitch_link", "torso",
                 (0, sign * SHOULDER_LATERAL_M, SHOULDER_HEIGHT_M),
                 Joint(p + "shoulder_pitch", (0, 1, 0), -3.0, 1.2, 80.0, 10.0, 0.02),
                 0.6, (0, 0, 0), ("sphere", (0.05,))),
            Link(p + "shoulder_roll_link", p + "shoulder_pitch_link", (0, 0, 0),
                 Joint(p + "shoulder_roll", (1, 0, 0), roll_lo, roll_hi, 80.0, 10.0, 0.02),
                 0.6, (0, 0, -0.03), ("cylinder", (0.045, 0.06))),
            Link(p + "upper_arm", p + "shoulder_roll_link", (0, 0, 0),
                 Joint(p + "shoulder_yaw", (0, 0, 1), -2.0, 2.0, 60.0, 10.0, 0.02),
                 1.8, (0, 0, -0.12), ("cylinder", (0.04, UPPER_ARM_LENGTH_M)),
                 visual_xyz=(0, 0, -UPPER_ARM_LENGTH_M / 2)),
            Link(p + "forearm", p + "upper_arm", (0, 0, -UPPER_ARM_LENGTH_M),
                 Joint(p + "elbow", (0, 1, 0), -2.5, 0.05, 60.0, 10.0, 0.02),
                 1.2, (0, 0, -0.11), ("cylinder", (0.035, FOREARM_LENGTH_M)),
                 visual_xyz=(0, 0, -FOREARM_LENGTH_M / 2)),
            Link(p + "wrist_yaw_link", p + "forearm", (0, 0, -FOREARM_LENGTH_M),
                 Joint(p + "wrist_yaw", (0, 0, 1), -2.0, 2.0, 40.0, 10.0, 0.01),
                 0.2, (0, 0, 0), ("cylinder", (0.03, 0.03))),
            Link(p + "wrist_pitch_link", p + "wrist_yaw_link", (0, 0, 0),
                 Joint(p + "wrist_pitch", (0, 1, 0), -1.2, 1.2, 40.0, 10.0, 0.01),
                 0.2, (0, 0, 0), ("box", (0.03, 0.04, 0.03))),
            Link(p + "hand", p + "wrist_pitch_link", (0, 0, 0),
                 Joint(p + "wrist_roll", (1, 0, 0), -1.2, 1.2, 40.0, 10.0, 0.01),
                 0.5, (0, 0, -HAND_OFFSET_M), ("sphere", (HAND_RADIUS_M,)),
                 color=(0.9, 0.6, 0.3)),
        ]
    # The torso absorbs the rounding so the total is exact.
    others = sum(link.mass for link in links if link.name != "torso")
    torso = next(link for link in links if link.name == "torso")
    torso.mass = TOTAL_MASS_KG - others
    return links


def _absolute_positions(links: list[Link]) -> dict[str, tuple[float, float, float]]:
    by_name = {link.name: link for link in links}
    result: dict[str, tuple[float, float, float]] = {}

    def resolve(name):
        if name in result:
            return result[name]
        link = by_name[name]
        if link.parent is None:
            value = link.xyz_in_parent
        else:
            base = resolve(link.parent)
            value = tuple(b + o for b, o in zip(base, link.xyz_in_parent, strict=True))
        result[name] = value
        return value

    for link in links:
        resolve(link.name)
    return result


def corner_offsets_in_foot() -> list[tuple[float, float, float]]:
    """The four sole-corner contact points in the foot frame, in meters (z at the sole)."""
    half_x, half_y = FOOT_LENGTH_M / 2, FOOT_WIDTH_M / 2
    return [
        (FOOT_FORWARD_OFFSET_M + sx * half_x, sy * half_y, -ANKLE_HEIGHT_M)
        for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1))
    ]


def make_sdf() -> str:
    links = _links()
    absolute = _absolute_positions(links)
    out = [
        '<?xml version="1.0"?>',
        "<!-- Generated by models/make_humanoid.py; edit that script, not this file. -->",
        '<sdf version="1.9" xmlns:drake="http://drake.mit.edu">',
        '  <model name="humanoid">',
    ]
    for link in links:
        ixx, iyy, izz = _inertia(link.mass, link.shape)
        pose = _xyz(absolute[link.name])
        visual_xyz = link.visual_xyz if link.visual_xyz is not None else link.com
        color = _xyz(link.color)
        out += [
            f'    <link name="{link.name}">',
            f"      <pose>{pose} 0 0 0</pose>",
            "      <inertial>",
            f"        <pose>{_xyz(link.com)} 0 0 0</pose>",
            f"        <mass>{link.mass:.9g}</mass>",
            f"        <inertia><ixx>{ixx:.9g}</ixx><iyy>{iyy:.9g}</iyy><izz>{izz:.9g}</izz>"
            "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>",
            "      </inertial>",
            f'      <visual name="{link.name}_visual">',
            f"        <pose>{_xyz(visual_xyz)} 0 0 0</pose>",
            f"        <geometry>{_geometry(link.shape)}</geometry>",
            f"        <material><diffuse>{color} 1</diffuse></material>",
            "      </visual>",
        ]
        if link.collision:
            out += [
                f'      <collision name="{link.name}_collision">',
                f"        <pose>{_xyz(visual_xyz)} 0 0 0</pose>",
                f"        <geometry>{_geometry(link.shape)}</geometry>",
                "      </collision>",
            ]
        if link.name.endswith("_foot"):
            for index, corner in enumerate(corner_offsets_in_foot()):
                # The sphere's lowest point is the corner: its centre sits one radius above.
                centre = (corner[0], corner[1], corner[2] + CORNER_RADIUS_M)
                out += [
                    f'      <collision name="{link.name}_corner_{index}">',
                    f"        <pose>{_xyz(centre)} 0 0 0</pose>",
                    f"        <geometry><sphere><radius>{CORNER_RADIUS_M}</radius>"
                    "</sphere></geometry>",
                    "      </collision>",
                ]
        if link.name.endswith("_hand"):
            out += [
                f'      <collision name="{link.name}_collision">',
                f"        <pose>{_xyz(link.com)} 0 0 0</pose>",
                f"        <geometry><sphere><radius>{HAND_RADIUS_M}</radius></sphere></geometry>",
                "      </collision>",
            ]
        out.append("    </link>")
        if link.joint is not None:
            joint = link.joint
            out += [
                f'    <joint name="{joint.name}" type="revolute">',
                f"      <parent>{link.parent}</parent>",
                f"      <child>{link.name}</child>",
                "      <axis>",
                f"        <xyz>{_xyz(joint.axis)}</xyz>",
                "        <limit>",
                f"          <lower>{joint.lower}</lower><upper>{joint.upper}</upper>",
                f"          <effort>{joint.effort}</effort><velocity>{joint.velocity}</velocity>",
                "        </limit>",
                f"        <dynamics><damping>{JOINT_DAMPING_NMS}</damping></dynamics>",
                "      </axis>",
                f"      <drake:rotor_inertia>{joint.rotor_inertia}</drake:rotor_inertia>",
                "      <drake:gear_ratio>1.0</drake:gear_ratio>",
                "    </joint>",
            ]
    # Frames named in the pinned interface.
    for name, body, xyz in _named_frames():
        out += [
            f'    <frame name="{name}" attached_to="{body}">',
            f'      <pose relative_to="{body}">{_xyz(xyz)} 0 0 0</pose>',
            "    </frame>",
        ]
    out += ["  </model>", "</sdf>", ""]
    return "\n".join(out)


def _named_frames() -> list[tuple[str, str, tuple[float, float, float]]]:
    """(name, body, position in the body frame in metres) of the pinned frames."""
    frames = []
    for side in ("left", "right"):
        sign = 1.0 if side == "left" else -1.0
        frames += [
            (f"{side}_sole", f"{side}_foot", (FOOT_FORWARD_OFFSET_M, 0.0, -ANKLE_HEIGHT_M)),
            (f"{side}_palm", f"{side}_hand", (0.0, 0.0, -HAND_OFFSET_M)),
            (f"{side}_shoulder", "torso", (0.0, sign * SHOULDER_LATERAL_M, SHOULDER_HEIGHT_M)),
        ]
    return frames


def make_urdf() -> str:
    """The rigid-body tree of ``make_sdf`` as URDF (no geometry, no rotor inertia)."""
    out = [
        '<?xml version="1.0"?>',
        "<!-- Generated by models/make_humanoid.py; edit that script, not this file. -->",
        "<!-- The controller's dynamics model: the tree of humanoid.sdf without geometry. -->",
        '<robot name="humanoid">',
    ]
    for link in _links():
        ixx, iyy, izz = _inertia(link.mass, link.shape)
        out += [
            f'  <link name="{link.name}">',
            "    <inertial>",
            f'      <origin xyz="{_xyz(link.com)}" rpy="0 0 0"/>',
            f'      <mass value="{link.mass:.9g}"/>',
            f'      <inertia ixx="{ixx:.9g}" iyy="{iyy:.9g}" izz="{izz:.9g}" '
            'ixy="0" ixz="0" iyz="0"/>',
            "    </inertial>",
            "  </link>",
        ]
        if link.joint is not None:
            joint = link.joint
            out += [
                f'  <joint name="{joint.name}" type="revolute">',
                f'    <parent link="{link.parent}"/>',
                f'    <child link="{link.name}"/>',
                f'    <origin xyz="{_xyz(link.xyz_in_parent)}" rpy="0 0 0"/>',
                f'    <axis xyz="{_xyz(joint.axis)}"/>',
                f'    <limit lower="{joint.lower}" upper="{joint.upper}" '
                f'effort="{joint.effort}" velocity="{joint.velocity}"/>',
                f'    <dynamics damping="{JOINT_DAMPING_NMS}"/>',
                "  </joint>",
            ]
    for name, body, xyz in _named_frames():
        out += [
            f'  <link name="{name}"/>',
            f'  <joint name="{name}_frame" type="fixed">',
            f'    <parent link="{body}"/>',
            f'    <child link="{name}"/>',
            f'    <origin xyz="{_xyz(xyz)}" rpy="0 0 0"/>',
            "  </joint>",
        ]
    out += ["</robot>", ""]
    return "\n".join(out)


def main() -> None:
    path = Path(__file__).with_name("humanoid.sdf")
    path.write_text(make_sdf())
    path.with_suffix(".urdf").write_text(make_urdf())
    links = _links()
    print(f"wrote {path} and {path.with_suffix('.urdf').name}: {len(links)} links, "
          f"{sum(1 for link in links if link.joint)} joints, "
          f"{sum(link.mass for link in links):.6f} kg")
    assert math.isclose(sum(link.mass for link in links), TOTAL_MASS_KG)


if __name__ == "__main__":
    main()
