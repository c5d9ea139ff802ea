"""MJCF text of one Nao: its body tree, default classes, servos, sensors and mark meshes.

One description (``envs.robot_description``) becomes the body tree that every scene embeds
(``envs.scene`` prefixes the names, ``r1/``, ``r2/``) and the standalone model that Pinocchio reads
(``standalone_robot_mjcf``), so simulation and control share one source of truth.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from envs.robot_description import (
    ACTUATED_JOINT_NAMES,
    CAMERA_FOVY_DEG,
    CAMERA_PITCH_DEG,
    CAMERA_POS_IN_HEAD,
    COUPLED_JOINT,
    FSR_NAMES,
    NaoModelOptions,
    joint_group,
    load_description,
)
from envs.robot_visuals import body_mesh, box_mesh, link_marks


def _fmt(values: Any) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.atleast_1d(values))


def rpy_to_quat(rpy: Any) -> np.ndarray:
    """Converts URDF fixed-axis roll-pitch-yaw to a MuJoCo quaternion.

    Args:
        rpy: ``(roll, pitch, yaw)`` [rad], rotation ``Rz(yaw) Ry(pitch) Rx(roll)``.

    Returns:
        Quaternion ``(w, x, y, z)``.
    """
    r, p, y = (0.5 * float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def _inertial_xml(link: dict[str, Any]) -> str:
    inertia = link["inertia"]
    full = [inertia[k] for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")]
    return f'<inertial pos="{_fmt(link["com"])}" mass="{link["mass"]:.9g}" fullinertia="{_fmt(full)}"/>'


# Collision/visual primitives per link, in the link frame: (type, attributes). Sizes come from the
# joint offsets of the data (limb lengths) and the Nao's outer dimensions.
def _link_geoms(link: str) -> list[tuple[str, str]]:
    desc = load_description()
    offsets = {j["name"]: np.array(j["xyz"]) for j in desc["joints"]}
    thigh = abs(offsets["LKneePitch"][2])
    tibia = abs(offsets["LAnklePitch"][2])
    bicep = offsets["LElbowYaw"][0]
    forearm = offsets["LWristYaw"][0]
    hand = offsets["LHand"]
    side = 1.0 if link.startswith(("L", "l_")) else -1.0
    if link == "torso":
        return [("body", 'type="box" size="0.045 0.055 0.09" pos="-0.008 0 0.025"')]
    if link == "Head":
        return [("body", 'type="sphere" size="0.062" pos="0 0 0.055"')]
    if link in ("LThigh", "RThigh"):
        return [("body", f'type="capsule" size="0.03" fromto="0 0 -0.015 0 0 {-thigh + 0.015:.4f}"')]
    if link in ("LTibia", "RTibia"):
        return [("body", f'type="capsule" size="0.027" fromto="0 0 -0.01 0 0 {-tibia + 0.015:.4f}"')]
    if link in ("LBicep", "RBicep"):
        return [("body", f'type="capsule" size="0.024" fromto="0.01 0 0 {bicep - 0.01:.4f} 0 0"')]
    if link in ("LForeArm", "RForeArm"):
        return [("body", f'type="capsule" size="0.022" fromto="0 0 0 {forearm:.4f} 0 0"')]
    if link in ("l_wrist", "r_wrist"):
        return [
            (
                "body",
                f'type="capsule" size="0.02" fromto="0 0 0 {hand[0] - 0.01:.4f} 0 {hand[2]:.4f}"',
            )
        ]
    if link in ("l_ankle", "r_ankle"):
        prefix = "LFoot" if side > 0 else "RFoot"
        pts = np.array([f["xyz"] for f in desc["fsr_frames"] if f["name"].startswith(prefix)], dtype=float)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre = 0.5 * (lo + hi)
        half = 0.5 * (hi - lo)
        hz = 0.012
        centre[2] = lo[2] + hz
        return [
            (
                "foot",
                f'type="box" size="{half[0]:.5f} {half[1]:.5f} {hz}" pos="{_fmt(centre)}"',
            )
        ]
    return []


BODY_RGBA = {"body": "0.92 0.92 0.9 1", "foot": "0.6 0.6 0.65 1"}
"""Colours of the shell and of the feet."""
COLLISION_GROUP = 3
"""Geom group of the collision primitives drawn through visual meshes (hidden by default)."""


def _mark_mesh_name(link: str, k: int) -> str:
    return f"nao_{link}_marks{k}"


def robot_assets_xml(options: NaoModelOptions | None = None) -> str:
    """MJCF ``<asset>`` entries of the robot: the meshes of its visual-only marks.

    Both robots of a scene share them (the meshes are in link frames, no prefix).

    Args:
        options: which marks exist; defaults to ``NaoModelOptions()``.

    Returns:
        ``<mesh>`` elements, one per link and colour of ``link_marks``.
    """
    opts = options or NaoModelOptions()
    lines = []
    for link in load_description()["links"]:
        for kind, attrs in _link_geoms(link):
            mesh = body_mesh(kind, attrs)
            if mesh is not None:
                verts, normals, faces = mesh
                lines.append(
                    f'    <mesh name="nao_{link}_visual" vertex="{_fmt(verts.ravel())}" '
                    f'normal="{_fmt(normals.ravel())}" face="{" ".join(str(i) for i in faces.ravel())}"/>'
                )
    for link, groups in link_marks(opts.marking_strips, opts.printed_details).items():
        for k, (_, boxes) in enumerate(groups):
            verts, normals, faces = box_mesh(boxes)
            lines.append(
                f'    <mesh name="{_mark_mesh_name(link, k)}" vertex="{_fmt(verts.ravel())}" '
                f'normal="{_fmt(normals.ravel())}" face="{" ".join(str(i) for i in faces.ravel())}"/>'
            )
    return "\n".join(lines)


def _camera_xyaxes() -> str:
    pitch = math.radians(CAMERA_PITCH_DEG)
    return f"0 -1 0 {math.sin(pitch):.9g} 0 {math.cos(pitch):.9g}"


def _joint_xml(joint: dict[str, Any], prefix: str, opts: NaoModelOptions) -> str:
    group = joint_group(joint["name"])
    armature = {
        "leg": opts.leg_armature,
        "arm": opts.arm_armature,
        "head": opts.arm_armature,
        "hand": opts.hand_armature,
    }[group]
    damping = opts.leg_damping if group == "leg" else opts.arm_damping
    return (
        f'<joint name="{prefix}{joint["name"]}" type="hinge" axis="{_fmt(joint["axis"])}" '
        f'range="{joint["lower"]:.9g} {joint["upper"]:.9g}" limited="true" '
        f'armature="{armature:.9g}" damping="{damping:.9g}"/>'
    )


def robot_body_xml(
    prefix: str = "",
    options: NaoModelOptions | None = None,
    pos: Any = (0.0, 0.0, 0.0),
    yaw: float = 0.0,
    free_joint: bool = True,
) -> str:
    """Generates the MJCF ``<body>`` tree of one Nao, rooted at its torso.

    Args:
        prefix: prefix of every name in the robot (``"r1/"`` in the scene, ``""`` standalone).
        options: servo and contact parameters; defaults to ``NaoModelOptions()``.
        pos: initial torso position in the parent frame [m].
        yaw: initial torso yaw in the parent frame [rad].
        free_joint: give the torso a free joint (a floating base).

    Returns:
        The MJCF text of the body tree; its mark geoms use the meshes of ``robot_assets_xml``,
        which the document must declare.
    """
    opts = options or NaoModelOptions()
    desc = load_description()
    children: dict[str, list[dict[str, Any]]] = {}
    for joint in desc["joints"]:
        children.setdefault(joint["parent"], []).append(joint)
    sites = _robot_sites(prefix, desc)
    marks = link_marks(opts.marking_strips, opts.printed_details)

    def body(link: str, joint: dict[str, Any] | None, indent: str) -> list[str]:
        if joint is None:
            quat = rpy_to_quat([0.0, 0.0, yaw])
            head = f'{indent}<body name="{prefix}{link}" pos="{_fmt(pos)}" quat="{_fmt(quat)}">'
        else:
            head = (
                f'{indent}<body name="{prefix}{link}" pos="{_fmt(joint["xyz"])}" '
                f'quat="{_fmt(rpy_to_quat(joint["rpy"]))}">'
            )
        lines = [head]
        inner = indent + "  "
        if joint is None and free_joint:
            lines.append(f'{inner}<freejoint name="{prefix}root"/>')
        elif joint is not None:
            lines.append(inner + _joint_xml(joint, prefix, opts))
        lines.append(inner + _inertial_xml(desc["links"][link]))
        lines.extend(inner + g for g in _link_geoms_xml(link, prefix, marks))
        lines.extend(inner + s for s in sites.get(link, []))
        if link == "Head":
            lines.append(
                f'{inner}<camera name="{prefix}head_camera" pos="{_fmt(CAMERA_POS_IN_HEAD)}" '
                f'xyaxes="{_camera_xyaxes()}" fovy="{CAMERA_FOVY_DEG}"/>'
            )
        for child in children.get(link, []):
            lines.extend(body(child["child"], child, inner))
        lines.append(f"{indent}</body>")
        return lines

    return "\n".join(body(desc["root_link"], None, "    "))


def _robot_sites(prefix: str, desc: dict[str, Any]) -> dict[str, list[str]]:
    """The ``<site>`` elements of one robot, per link (torso, IMU, soles, grasps, head, FSRs)."""
    sites: dict[str, list[str]] = {}

    def add_site(link: str, text: str) -> None:
        sites.setdefault(link, []).append(text)

    frames = {f["child"]: f for f in desc["frames"]}
    add_site("torso", f'<site name="{prefix}torso_site" pos="0 0 0" size="0.01"/>')
    imu = frames["ImuTorsoAccelerometer_frame"]
    add_site("torso", f'<site name="{prefix}imu" pos="{_fmt(imu["xyz"])}" size="0.005"/>')
    for sole, ankle in (("l_sole", "l_ankle"), ("r_sole", "r_ankle")):
        add_site(ankle, f'<site name="{prefix}{sole}" pos="{_fmt(frames[sole]["xyz"])}" size="0.005"/>')
    for grasp, gripper in (("l_grasp", "l_gripper"), ("r_grasp", "r_gripper")):
        add_site(gripper, f'<site name="{prefix}{grasp}" pos="0 0 0" size="0.008" rgba="1 0 0 1"/>')
    add_site("Head", f'<site name="{prefix}gaze" pos="{_fmt(frames["gaze"]["xyz"])}" size="0.005"/>')
    add_site(
        "Head",
        f'<site name="{prefix}head_camera" pos="{_fmt(CAMERA_POS_IN_HEAD)}" '
        f'xyaxes="{_camera_xyaxes()}" size="0.005"/>',
    )
    for fsr in desc["fsr_frames"]:
        ankle = fsr["parent"]
        add_site(
            ankle,
            f'<site name="{prefix}{fsr["child"].removesuffix("_frame")}" type="box" '
            f'size="0.022 0.018 0.012" pos="{_fmt(fsr["xyz"])}" rgba="0 0 1 0.0"/>',
        )
    return sites


def _link_geoms_xml(
    link: str, prefix: str, marks: dict[str, tuple[tuple[str, tuple[Any, ...]], ...]]
) -> list[str]:
    """The ``<geom>`` elements of one link: its primitives (and their visual meshes), its marks."""
    out = []
    for kind, attrs in _link_geoms(link):
        cls = "nao_foot" if kind == "foot" else "nao_body"
        if body_mesh(kind, attrs) is None:
            out.append(f'<geom name="{prefix}{link}_geom" class="{cls}" {attrs}/>')
            continue
        # Drawn as a visual mesh (``robot_assets_xml``); the primitive collides, unseen.
        out.append(f'<geom name="{prefix}{link}_geom" class="{cls}" group="{COLLISION_GROUP}" {attrs}/>')
        out.append(
            f'<geom name="{prefix}{link}_visual" class="nao_visual" type="mesh" '
            f'mesh="nao_{link}_visual" rgba="{BODY_RGBA[kind]}"/>'
        )
    # Strips, printed details and the camera housing: one mesh per colour (``link_marks``).
    for k, (rgba, _) in enumerate(marks.get(link, ())):
        out.append(
            f'<geom name="{prefix}{link}_marks{k}" class="nao_strip" type="mesh" '
            f'mesh="{_mark_mesh_name(link, k)}" rgba="{rgba}"/>'
        )
    return out


def robot_defaults_xml(options: NaoModelOptions | None = None) -> str:
    """MJCF ``<default>`` classes used by the robot bodies (collision bits, colours).

    Collision bits: the floor and obstacles have contype 1; robot geoms contype 2 / conaffinity 1
    (they touch the floor and obstacles, not each other or the table; self-collision is off).

    Args:
        options: servo and contact parameters; defaults to ``NaoModelOptions()``.

    Returns:
        The MJCF text of the default classes.
    """
    opts = options or NaoModelOptions()
    return f"""
    <default class="nao_body">
      <geom contype="2" conaffinity="1" condim="3" rgba="{BODY_RGBA["body"]}" friction="0.8 0.005 0.0001"/>
    </default>
    <default class="nao_foot">
      <geom contype="2" conaffinity="1" condim="3" rgba="{BODY_RGBA["foot"]}"
            friction="{opts.foot_friction:.6g} 0.005 0.0001" solref="0.005 1" priority="1"/>
    </default>
    <default class="nao_visual">
      <geom contype="0" conaffinity="0" mass="0"/>
    </default>
    <default class="nao_strip">
      <geom contype="0" conaffinity="0" rgba="0.02 0.02 0.02 1" mass="0"/>
    </default>"""


def robot_actuators_xml(prefix: str = "", options: NaoModelOptions | None = None) -> str:
    """MJCF position servos of one robot (25, in ``ACTUATED_JOINT_NAMES`` order).

    Args:
        prefix: the robot's name prefix.
        options: servo parameters; defaults to ``NaoModelOptions()``.

    Returns:
        The MJCF ``<position>`` elements.
    """
    opts = options or NaoModelOptions()
    desc = {j["name"]: j for j in load_description()["joints"]}
    kp = {"leg": opts.leg_kp, "arm": opts.arm_kp, "head": opts.head_kp, "hand": opts.hand_kp}
    lines = []
    for name in ACTUATED_JOINT_NAMES:
        joint = desc[name]
        force = opts.force_scale * joint["effort"]
        lines.append(
            f'    <position name="{prefix}{name}" joint="{prefix}{name}" kp="{kp[joint_group(name)]:.6g}" '
            f'ctrlrange="{joint["lower"]:.9g} {joint["upper"]:.9g}" ctrllimited="true" '
            f'forcerange="{-force:.6g} {force:.6g}" forcelimited="true"/>'
        )
    return "\n".join(lines)


def robot_equality_xml(prefix: str = "") -> str:
    """MJCF equality that couples RHipYawPitch to LHipYawPitch (one motor on the real robot)."""
    return (
        f'    <joint name="{prefix}hip_yaw_pitch_coupling" joint1="{prefix}{COUPLED_JOINT}" '
        f'joint2="{prefix}LHipYawPitch" polycoef="0 1 0 0 0" solref="0.005 1"/>'
    )


def robot_sensors_xml(prefix: str = "") -> str:
    """MJCF sensors of one robot: gyro, accelerometer, torso orientation, eight FSRs."""
    lines = [
        f'    <gyro name="{prefix}gyro" site="{prefix}imu"/>',
        f'    <accelerometer name="{prefix}accel" site="{prefix}imu"/>',
        f'    <framequat name="{prefix}torso_quat" objtype="site" objname="{prefix}torso_site"/>',
    ]
    lines += [f'    <touch name="{prefix}{n}" site="{prefix}{n}"/>' for n in FSR_NAMES]
    return "\n".join(lines)


def standalone_robot_mjcf(options: NaoModelOptions | None = None, timestep: float = 0.002) -> str:
    """One Nao on a free joint, without a floor: the model Pinocchio reads.

    Args:
        options: servo and contact parameters.
        timestep: physics step [s].

    Returns:
        A complete MJCF document.
    """
    return f"""<mujoco model="nao_h25">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{timestep}" integrator="implicitfast"/>
  <default>{robot_defaults_xml(options)}
  </default>
  <asset>
{robot_assets_xml(options)}
  </asset>
  <worldbody>
{robot_body_xml("", options, pos=(0, 0, 0.33))}
  </worldbody>
  <equality>
{robot_equality_xml("")}
  </equality>
  <actuator>
{robot_actuators_xml("", options)}
  </actuator>
  <sensor>
{robot_sensors_xml("")}
  </sensor>
</mujoco>"""
