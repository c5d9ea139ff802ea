"""The Nao H25 V5 model, generated from its parameter data for MuJoCo and Pinocchio alike.

One description, ``assets/nao_h25_v50.json`` (numbers from the ros-naoqi URDF, see
``assets/ATTRIBUTION.md``), is turned into an MJCF body tree here. The same MJCF (with a free joint
and no scene) feeds Pinocchio's MJCF reader, so simulation and control share one source of truth.

Model facts (see ``NaoModelOptions``):
    * 26 joints in the data's order, 25 actuated: ``RHipYawPitch`` mirrors ``LHipYawPitch`` through
      a joint equality (one motor drives both on the real robot).
    * Position servos whose torque is limited to ``force_scale`` times the URDF efforts, with joint
      armature and damping (the nearly massless hand links need armature to stay stable).
    * Box feet matching the FSR rectangle, capsules for limbs, a box torso, a sphere head, an RGB-D
      camera (the paper's Xtion) on top of the head, black marking strips on the body.
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from envs.errors import ConfigError

DATA_PATH = Path(__file__).parent / "assets" / "nao_h25_v50.json"


@functools.lru_cache(maxsize=1)
def load_description() -> dict[str, Any]:
    """Loads the Nao parameter data (joints, links, frames, FSR frames).

    Returns:
        The parsed JSON document (cached; do not mutate).
    """
    with DATA_PATH.open() as f:
        return json.load(f)


JOINT_NAMES: tuple[str, ...] = tuple(j["name"] for j in load_description()["joints"])
"""The 26 joints, in the data's (and the model's) tree order."""
COUPLED_JOINT = "RHipYawPitch"
"""The joint that mirrors ``LHipYawPitch`` through an equality constraint (not actuated)."""
ACTUATED_JOINT_NAMES: tuple[str, ...] = tuple(n for n in JOINT_NAMES if n != COUPLED_JOINT)
"""The 25 actuated joints: the action and encoder order of the environment."""
SITE_NAMES: tuple[str, ...] = (
    "torso_site",
    "imu",
    "l_sole",
    "r_sole",
    "l_grasp",
    "r_grasp",
    "head_camera",
    "gaze",
)
"""Named sites of every robot (prefixed in scenes, e.g. ``r1/l_sole``)."""
FSR_NAMES: tuple[str, ...] = (
    "LFsrFL",
    "LFsrFR",
    "LFsrRL",
    "LFsrRR",
    "RFsrFL",
    "RFsrFR",
    "RFsrRL",
    "RFsrRR",
)
"""Foot force sensors: left foot front-left, front-right, rear-left, rear-right, then the right."""

CAMERA_WIDTH = 320
"""Default head camera image width [px]."""
CAMERA_HEIGHT = 240
"""Default head camera image height [px]."""
CAMERA_FOVY_DEG = 45.0
"""Head camera vertical field of view [deg] (58 deg horizontal at 4:3)."""
CAMERA_PITCH_DEG = 10.0
"""Downward pitch of the head camera mount [deg], so the other robot and the floor are in view."""
CAMERA_POS_IN_HEAD = (0.045, 0.0, 0.14)
"""Position of the head camera's optical centre in the ``Head`` link frame [m]."""

LEG_JOINT_KEYS = ("Hip", "Knee", "Ankle")
HEAD_JOINTS = ("HeadYaw", "HeadPitch")
HAND_JOINTS = ("LHand", "RHand")


@dataclass(frozen=True)
class NaoModelOptions:
    """Servo and contact parameters of the generated Nao.

    Attributes:
        leg_kp: position gain of the leg servos [N m/rad].
        arm_kp: position gain of the shoulder, elbow and wrist servos [N m/rad].
        head_kp: position gain of the head servos [N m/rad].
        hand_kp: position gain of the hand (gripper) servos [N m/rad].
        force_scale: servo torque limit as a multiple of the URDF effort [-]; the efforts are the
            motors' nominal torques, stall torque is several times higher (NOTES.md).
        leg_armature: reflected rotor inertia of the leg joints [kg m^2].
        arm_armature: reflected rotor inertia of the arm and head joints [kg m^2].
        hand_armature: reflected rotor inertia of the hand joints [kg m^2].
        leg_damping: viscous damping of the leg joints [N m s/rad].
        arm_damping: viscous damping of the arm, head and hand joints [N m s/rad].
        foot_friction: sliding friction coefficient of the feet [-].
        marking_strips: add the black tape strips that give the visual tracker texture.
        printed_details: add dark and light patches (visual only) like the real Nao's printed
            shell details on the torso, head, arms and camera, for more tracker features.
    """

    leg_kp: float = 120.0
    arm_kp: float = 25.0
    head_kp: float = 10.0
    hand_kp: float = 5.0
    force_scale: float = 2.0
    leg_armature: float = 0.01
    arm_armature: float = 0.005
    hand_armature: float = 0.002
    leg_damping: float = 0.3
    arm_damping: float = 0.1
    foot_friction: float = 1.0
    marking_strips: bool = True
    printed_details: bool = True

    def __post_init__(self) -> None:
        for name in (
            "leg_kp",
            "arm_kp",
            "head_kp",
            "hand_kp",
            "force_scale",
            "leg_armature",
            "arm_armature",
            "hand_armature",
            "foot_friction",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"NaoModelOptions.{name} must be a positive number, got {value!r}")
        for name in ("leg_damping", "arm_damping"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ConfigError(f"NaoModelOptions.{name} must be >= 0, got {value!r}")


def joint_group(name: str) -> str:
    """Names the servo group of a joint.

    Args:
        name: joint name from ``JOINT_NAMES``.

    Returns:
        One of ``"leg"``, ``"head"``, ``"hand"``, ``"arm"``.
    """
    if name in HEAD_JOINTS:
        return "head"
    if name in HAND_JOINTS:
        return "hand"
    if any(key in name for key in LEG_JOINT_KEYS):
        return "leg"
    return "arm"


def joint_limits() -> tuple[np.ndarray, np.ndarray]:
    """Joint position limits of the 26 joints, in ``JOINT_NAMES`` order.

    Returns:
        ``(lower, upper)`` arrays [rad].
    """
    joints = load_description()["joints"]
    return (
        np.array([j["lower"] for j in joints], dtype=float),
        np.array([j["upper"] for j in joints], dtype=float),
    )


def joint_velocity_limits() -> np.ndarray:
    """Joint velocity limits of the 26 joints, in ``JOINT_NAMES`` order [rad/s]."""
    return np.array([j["velocity"] for j in load_description()["joints"]], dtype=float)


def joint_efforts() -> np.ndarray:
    """URDF efforts (nominal torques) of the 26 joints, in ``JOINT_NAMES`` order [N m]."""
    return np.array([j["effort"] for j in load_description()["joints"]], dtype=float)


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


# Black strips (visual only) on the front of the torso, the head and the thighs: six per robot, as
# the paper's tape, so that corner features exist on the robot the other one tracks. Like real tape
# they are not quite square to the body: a slanted edge keeps its sub-pixel position in the aliased
# rendering (its pixel steps move), an edge along the pixel rows or columns jumps a whole pixel.
_STRIPS: dict[str, list[str]] = {
    "torso": [
        'type="box" size="0.002 0.05 0.006" pos="0.038 0 0.08" euler="0.12 0 0"',
        'type="box" size="0.002 0.006 0.045" pos="0.038 0.025 0.02" euler="-0.15 0 0"',
        'type="box" size="0.002 0.05 0.006" pos="0.038 0 -0.03" euler="-0.1 0 0"',
        'type="box" size="0.002 0.006 0.03" pos="0.038 -0.03 0.03" euler="0.6 0 0"',
    ],
    "Head": ['type="box" size="0.006 0.04 0.005" pos="0.058 0 0.06" euler="0.12 0 0"'],
    "LThigh": ['type="box" size="0.004 0.02 0.005" pos="0.03 0 -0.05" euler="0.15 0 0"'],
    "RThigh": ['type="box" size="0.004 0.02 0.005" pos="0.03 0 -0.05" euler="-0.15 0 0"'],
}


# Printed details (visual only): the real Nao's shell carries logos, joint covers, eye and ear rings
# and seams; here they are dark and light patches, scattered without overlap (seeded, so the model is
# deterministic) over the faces the other robot's camera sees, so that the visual feedback finds
# GFTT corners on more of the robot than the six strips. Each patch is a thin box tangent to its
# surface, in the ``nao_strip`` class (no contact, no mass; the links' inertials are explicit).
_DETAIL_SEED = 2016
TORSO_HALF = (0.005, 0.008)
TORSO_GAP = 0.006
HEAD_HALF = (0.007, 0.01)
HEAD_GAP = 0.012
_DETAIL_COLOURS = ("0.02 0.02 0.02 1", "0.02 0.02 0.02 1", "0.3 0.32 0.36 1")


def _parse_strip(attrs: str) -> tuple[np.ndarray, np.ndarray, float]:
    """(size, pos, euler x angle) of a strip's attribute string."""
    fields = dict(re.findall(r'(\w+)="([^"]*)"', attrs))
    size = np.array(fields["size"].split(), dtype=float)
    pos = np.array(fields["pos"].split(), dtype=float)
    angle = float(fields.get("euler", "0 0 0").split()[0])
    return size, pos, angle


BODY_RGBA = {"body": "0.92 0.92 0.9 1", "foot": "0.6 0.6 0.65 1"}
"""Colours of the shell and of the feet."""
COLLISION_GROUP = 3
"""Geom group of the collision primitives drawn through visual meshes (hidden by default)."""
MARK_BLACK = "0.02 0.02 0.02 1"
"""Colour of the tape strips, the camera and the dark printed details (``nao_strip`` class)."""


@dataclass(frozen=True)
class MarkBox:
    """One visual-only box on a link: a tape strip, a printed detail or the camera housing.

    Attributes:
        centre: centre in the link frame [m].
        rot: (3, 3) rotation whose columns are the box's axes in the link frame.
        half: half extents along the box's axes [m].
        rgba: colour, as MJCF ``rgba`` text.
    """

    centre: tuple[float, float, float]
    rot: tuple[tuple[float, float, float], ...]
    half: tuple[float, float, float]
    rgba: str

    @classmethod
    def tangent(
        cls, centre: np.ndarray, x: np.ndarray, y: np.ndarray, half: tuple[float, ...], rgba: str
    ) -> MarkBox:
        """A thin box centred at ``centre`` with its faces along ``x`` and ``y``.

        The numbers are rounded as MJCF text of ``pos``/``xyaxes``/``size`` was (6 decimals for
        the position and the axes, 5 for the sizes) and the axes are orthonormalised as MuJoCo
        orthonormalises ``xyaxes``.
        """
        ax = np.round(np.asarray(x, dtype=float), 6)
        ay = np.round(np.asarray(y, dtype=float), 6)
        ax = ax / np.linalg.norm(ax)
        ay = ay - (ay @ ax) * ax
        ay = ay / np.linalg.norm(ay)
        rot = np.column_stack([ax, ay, np.cross(ax, ay)])
        return cls(
            centre=tuple(float(v) for v in np.round(centre, 6)),
            rot=tuple(tuple(float(v) for v in row) for row in rot),
            half=tuple(round(float(h), 5) for h in half),
            rgba=rgba,
        )

    @classmethod
    def strip(cls, attrs: str, rgba: str = MARK_BLACK) -> MarkBox:
        """A box from a ``_STRIPS`` attribute string (``size``, ``pos``, ``euler`` about x)."""
        size, pos, angle = _parse_strip(attrs)
        c, s = math.cos(angle), math.sin(angle)
        rot = ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))
        return cls(tuple(float(v) for v in pos), rot, tuple(float(v) for v in size), rgba)


def _box_mesh(boxes: tuple[MarkBox, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangles of several boxes in one mesh: 4 vertices with the face's normal per face.

    Returns:
        ``(vertices (24 n, 3) [m], normals (24 n, 3), faces (12 n, 3) vertex indices)``, each
        face wound counter-clockwise seen from outside.
    """
    verts, normals, faces = [], [], []
    for box in boxes:
        rot, centre, half = np.array(box.rot), np.array(box.centre), np.array(box.half)
        for axis in range(3):
            for sign in (-1.0, 1.0):
                n = np.zeros(3)
                n[axis] = sign
                u = np.zeros(3)
                u[(axis + 1) % 3] = 1.0
                v = np.cross(n, u)  # (u, v, n) right-handed: counter-clockwise about n
                base = len(verts)
                for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                    local = (n + a * u + b * v) * half
                    verts.append(centre + rot @ local)
                    normals.append(rot @ n)
                faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(verts), np.array(normals), np.array(faces, dtype=int)


BODY_SLICES = 12
"""Slices around a limb's visual capsule mesh (the scene's ``<quality numslices>``)."""
BODY_CAP_RINGS = 4
"""Latitude rings of each half sphere of a limb's visual capsule (``numstacks / 2`` of MuJoCo's)."""


def _z_to(v: np.ndarray) -> np.ndarray:
    """Rotation matrix turning +z onto the unit vector ``v`` the shortest way (MuJoCo's fromto)."""
    axis = np.cross([0.0, 0.0, 1.0], v)
    sin, cos = float(np.linalg.norm(axis)), float(v[2])
    if sin < 1e-10:
        return np.eye(3) if cos > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / sin
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + sin * kx + (1.0 - cos) * (kx @ kx)


def _capsule_mesh(p0: np.ndarray, p1: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A capsule from ``p0`` to ``p1`` as MuJoCo draws it, without the cylinder's stacks.

    The same ``BODY_SLICES`` slices (at the same azimuths about the axis) and ``BODY_CAP_RINGS``
    rings per half sphere as the built-in capsule, so the outline is the same; the straight
    cylinder is one band of quads instead of ``numstacks`` (MuJoCo subdivides it along its
    length only for per-vertex lighting, which along a straight side barely changes).

    Returns:
        ``(vertices (n, 3) [m], normals (n, 3), faces (m, 3))``, wound counter-clockwise seen
        from outside.
    """
    axis = p1 - p0
    half = 0.5 * float(np.linalg.norm(axis))
    rot, centre = _z_to(axis / (2.0 * half)), 0.5 * (p0 + p1)
    # rings from the bottom pole up: (elevation [rad], z offset of the sphere centre [m])
    rings = [(-0.5 * math.pi * i / BODY_CAP_RINGS, -half) for i in range(BODY_CAP_RINGS - 1, 0, -1)]
    rings += [(0.0, -half), (0.0, half)]
    rings += [(0.5 * math.pi * i / BODY_CAP_RINGS, half) for i in range(1, BODY_CAP_RINGS)]
    az = 2.0 * math.pi * np.arange(BODY_SLICES) / BODY_SLICES
    normals = [np.array([0.0, 0.0, -1.0])]
    points = [np.array([0.0, 0.0, -half - radius])]
    for el, z in rings:
        for a in az:
            n = np.array([math.cos(a) * math.cos(el), math.sin(a) * math.cos(el), math.sin(el)])
            normals.append(n)
            points.append(radius * n + [0.0, 0.0, z])
    normals.append(np.array([0.0, 0.0, 1.0]))
    points.append(np.array([0.0, 0.0, half + radius]))
    top, n = len(points) - 1, BODY_SLICES
    faces = [(0, 1 + (j + 1) % n, 1 + j) for j in range(n)]
    for i in range(len(rings) - 1):
        lo, hi = 1 + i * n, 1 + (i + 1) * n
        for j in range(n):
            k = (j + 1) % n
            faces += [(lo + j, lo + k, hi + k), (lo + j, hi + k, hi + j)]
    last = 1 + (len(rings) - 1) * n
    faces += [(last + j, last + (j + 1) % n, top) for j in range(n)]
    verts = np.array(points) @ rot.T + centre
    return verts, np.array(normals) @ rot.T, np.array(faces, dtype=int)


def _body_mesh(kind: str, attrs: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The visual mesh of a limb (capsule) or a foot (box) of ``_link_geoms``, else None.

    The torso box and the head sphere are drawn as they are: the torso's face is large in the
    other robot's view and MuJoCo's subdivided box lights it closer to per-pixel lighting.
    """
    fields = dict(re.findall(r'(\w+)="([^"]*)"', attrs))
    size = np.array(fields["size"].split(), dtype=float)
    if fields["type"] == "capsule":
        ends = np.array(fields["fromto"].split(), dtype=float)
        return _capsule_mesh(ends[:3], ends[3:], float(size[0]))
    if kind == "foot":
        pos = np.array(fields.get("pos", "0 0 0").split(), dtype=float)
        box = MarkBox(tuple(pos), ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), tuple(size), "")
        return _box_mesh((box,))
    return None


def _rects_overlap(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """Whether two oriented rectangles ``(cu, cv, hu, hv, angle)`` overlap (separating axes)."""
    axes = []
    corners = []
    for cu, cv, hu, hv, ang in (a, b):
        e1 = np.array([math.cos(ang), math.sin(ang)])
        e2 = np.array([-e1[1], e1[0]])
        axes += [e1, e2]
        c = np.array([cu, cv])
        corners.append([c + su * hu * e1 + sv * hv * e2 for su in (-1, 1) for sv in (-1, 1)])
    for axis in axes:
        pa = [float(p @ axis) for p in corners[0]]
        pb = [float(p @ axis) for p in corners[1]]
        if max(pa) < min(pb) or max(pb) < min(pa):
            return False
    return True


def _scatter_patches(
    rng: np.random.Generator,
    u_range: tuple[float, float],
    v_range: tuple[float, float],
    keep_out: list[tuple[float, ...]],
    half_range: tuple[float, float],
    gap: float,
    tries: int = 4000,
) -> list[tuple[float, ...]]:
    """Rectangles ``(cu, cv, hu, hv, angle)`` scattered in a face chart without overlap.

    Each is ``gap`` [m] from the others and from ``keep_out`` and turned by a random angle: a
    slanted edge keeps its sub-pixel position in an aliased rendering (its steps move), an edge
    along the pixel grid does not.
    """
    placed: list[tuple[float, ...]] = []
    for _ in range(tries):
        hu, hv = rng.uniform(*half_range, size=2)
        angle = rng.uniform(0.15, 0.5 * math.pi - 0.15)
        reach = math.hypot(hu, hv)
        cu = rng.uniform(u_range[0] + reach, u_range[1] - reach)
        cv = rng.uniform(v_range[0] + reach, v_range[1] - reach)
        grown = (cu, cv, hu + gap, hv + gap, angle)
        if any(_rects_overlap(grown, r) for r in keep_out + placed):
            continue
        placed.append((cu, cv, hu, hv, angle))
    return placed


@functools.lru_cache(maxsize=1)
def _printed_details() -> dict[str, tuple[MarkBox, ...]]:
    """Visual-only patches (thin boxes) per link, generated once.

    The torso front, the face and the forearms carry patches; the upper arms do not: they swing
    with the shoulders as the arms follow the load and lie along the robot's outline, and their
    patches made the visual feedback worse, in the static tests and during a walk alike.
    """
    out: dict[str, list[MarkBox]] = {}

    def face(link: str, k: int, u_range, v_range, keep, half, gap, place) -> None:
        rng = np.random.default_rng([_DETAIL_SEED, k])  # one stream per face: faces independent
        for patch in _scatter_patches(rng, u_range, v_range, keep, half, gap):
            centre, e_u, e_v, depth = place(patch)
            _, _, hu, hv, angle = patch
            x = math.cos(angle) * e_u + math.sin(angle) * e_v
            y = -math.sin(angle) * e_u + math.cos(angle) * e_v
            rgba = _DETAIL_COLOURS[int(rng.integers(len(_DETAIL_COLOURS)))]
            out.setdefault(link, []).append(MarkBox.tangent(centre, x, y, (hu, hv, depth), rgba))

    ey, ez = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    # torso front (x = 0.037; chart u = y, v = z), around the four torso strips
    keep = []
    for attrs in _STRIPS["torso"]:
        size, pos, angle = _parse_strip(attrs)
        keep.append((pos[1], pos[2], size[1], size[2], angle))
    face(
        "torso", 0, (-0.05, 0.05), (-0.06, 0.11), keep, TORSO_HALF, TORSO_GAP,
        lambda p: (np.array([0.0385, p[0], p[1]]), ey, ez, 0.0015),
    )  # fmt: skip
    # head sphere (centre z = 0.055, r = 0.062; chart u = r az, v = r el), around its strip
    r, hc = 0.062, np.array([0.0, 0.0, 0.055])

    def on_head(p: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        az, el = p[0] / r, p[1] / r
        n = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        e_u = np.array([-math.sin(az), math.cos(az), 0.0])
        sag = max(p[2], p[3]) ** 2 / (2 * r)
        return hc + (r + 0.0005) * n, e_u, np.cross(n, e_u), 0.001 + sag

    keep = [(0.0, 0.005, 0.043, 0.006, 0.12)]
    face("Head", 1, (-0.055, 0.055), (-0.045, 0.05), keep, HEAD_HALF, HEAD_GAP, on_head)
    # forearms (capsules along the link x axis; chart u = x, v = r phi)
    radius = 0.022
    x1 = {j["name"]: j["xyz"] for j in load_description()["joints"]}["LWristYaw"][0]
    ex = np.array([1.0, 0.0, 0.0])

    def on_forearm(p: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        phi = p[1] / radius
        n = np.array([0.0, math.cos(phi), math.sin(phi)])
        sag = max(p[2], p[3]) ** 2 / (2 * radius)
        return ex * p[0] + (radius + 0.0005) * n, ex, np.cross(n, ex), 0.001 + sag

    span = (-math.pi * radius, math.pi * radius)
    for k, side in enumerate("LR"):
        face(f"{side}ForeArm", 2 + k, (0.0, x1), span, [], (0.007, 0.01), 0.012, on_forearm)
    return {k: tuple(v) for k, v in out.items()}


XTION = MarkBox(
    centre=(round(CAMERA_POS_IN_HEAD[0] - 0.02, 4), 0.0, round(CAMERA_POS_IN_HEAD[2] - 0.005, 4)),
    rot=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    half=(0.018, 0.09, 0.015),
    rgba=MARK_BLACK,
)
"""The RGB-D camera's housing on top of the head (``Head`` link frame)."""


@functools.lru_cache(maxsize=4)
def link_marks(
    marking_strips: bool = True, printed_details: bool = True
) -> dict[str, tuple[tuple[str, tuple[MarkBox, ...]], ...]]:
    """The visual-only boxes of every link, grouped by colour (black first).

    Each group is drawn as one mesh geom (``robot_assets_xml``): the renderer's cost grows with
    the number of geoms and their vertices, not with what a mesh holds, and a box drawn as a mesh
    has 12 triangles where MuJoCo's built-in box has ``numquads`` squared times more. The boxes
    and their colours are the ones the strips, details and camera housing always had.

    Args:
        marking_strips: include the tape strips (``NaoModelOptions.marking_strips``).
        printed_details: include the printed details (``NaoModelOptions.printed_details``).

    Returns:
        Per link name, ``(rgba, boxes)`` pairs.
    """
    per_link: dict[str, list[MarkBox]] = {}
    if marking_strips:
        for link, strips in _STRIPS.items():
            per_link.setdefault(link, []).extend(MarkBox.strip(a) for a in strips)
    if printed_details:
        for link, boxes in _printed_details().items():
            per_link.setdefault(link, []).extend(boxes)
    per_link.setdefault("Head", []).append(XTION)
    out = {}
    for link, boxes in per_link.items():
        colours = sorted({b.rgba for b in boxes}, key=lambda c: (c != MARK_BLACK, c))
        out[link] = tuple((c, tuple(b for b in boxes if b.rgba == c)) for c in colours)
    return out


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
            mesh = _body_mesh(kind, attrs)
            if mesh is not None:
                verts, normals, faces = mesh
                lines.append(
                    f'    <mesh name="nao_{link}_visual" vertex="{_fmt(verts.ravel())}" '
                    f'normal="{_fmt(normals.ravel())}" face="{" ".join(str(i) for i in faces.ravel())}"/>'
                )
    for link, groups in link_marks(opts.marking_strips, opts.printed_details).items():
        for k, (_, boxes) in enumerate(groups):
            verts, normals, faces = _box_mesh(boxes)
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

    marks = link_marks(opts.marking_strips, opts.printed_details)

    def geoms(link: str) -> list[str]:
        out = []
        for kind, attrs in _link_geoms(link):
            cls = "nao_foot" if kind == "foot" else "nao_body"
            if _body_mesh(kind, attrs) is None:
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
        lines.extend(inner + g for g in geoms(link))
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


def build_pinocchio_model(options: NaoModelOptions | None = None) -> Any:
    """Builds the Pinocchio model of one Nao from the same generated MJCF.

    The root is a free flyer (configuration ``x y z qx qy qz qw`` then the 26 joints in
    ``JOINT_NAMES`` order); every MJCF site is a Pinocchio frame of the same name.

    Args:
        options: servo parameters (they do not change kinematics or inertia).

    Returns:
        A ``pinocchio.Model``.
    """
    import pinocchio as pin

    xml = standalone_robot_mjcf(options)
    fd, path = tempfile.mkstemp(suffix=".xml", prefix="nao_")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(xml)
        return pin.buildModelFromMJCF(path)
    finally:
        os.unlink(path)


@functools.lru_cache(maxsize=1)
def nominal_posture() -> np.ndarray:
    """The nominal carrying posture: 26 joint angles in ``JOINT_NAMES`` order [rad].

    Legs crouched with the feet flat under the hips (knees 1.0 rad, CoM about 0.26 m high); both
    grasp sites on the table's handle line, ``PIVOT_AHEAD_OF_PELVIS`` in front of the torso and
    ``HAND_HALF_SPACING`` to either side, found by damped least squares on the MuJoCo model.
    """
    import mujoco

    from envs.geometry import HAND_HALF_SPACING, PIVOT_AHEAD_OF_PELVIS

    model = mujoco.MjModel.from_xml_string(standalone_robot_mjcf())
    data = mujoco.MjData(model)
    q = np.zeros(len(JOINT_NAMES))
    idx = {n: i for i, n in enumerate(JOINT_NAMES)}
    for side in "LR":
        q[idx[f"{side}HipPitch"]] = -0.5
        q[idx[f"{side}KneePitch"]] = 1.0
        q[idx[f"{side}AnklePitch"]] = -0.5
    rest = {
        "LShoulderPitch": 0.9, "LShoulderRoll": 0.0, "LElbowYaw": -1.2, "LElbowRoll": -0.6,
        "LWristYaw": 0.0, "LHand": 0.5,
        "RShoulderPitch": 0.9, "RShoulderRoll": 0.0, "RElbowYaw": 1.2, "RElbowRoll": 0.6,
        "RWristYaw": 0.0, "RHand": 0.5,
    }  # fmt: skip
    for name, value in rest.items():
        q[idx[name]] = value
    q_rest = q.copy()
    lower, upper = joint_limits()
    hand_z = -0.02  # grasp height relative to the torso frame [m]
    for side, sign in (("l", 1.0), ("r", -1.0)):
        arm = [n for n in JOINT_NAMES if n.startswith(side.upper()) and joint_group(n) == "arm"]
        cols = np.array([idx[n] for n in arm])
        target = np.array([PIVOT_AHEAD_OF_PELVIS, sign * HAND_HALF_SPACING, hand_z])
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{side}_grasp")
        jacp = np.zeros((3, model.nv))
        for _ in range(200):
            data.qpos[:3] = 0.0
            data.qpos[3:7] = (1, 0, 0, 0)
            data.qpos[7:] = q
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            err = target - data.site_xpos[site]
            if np.linalg.norm(err) < 1e-10:
                break
            mujoco.mj_jacSite(model, data, jacp, None, site)
            J = jacp[:, 6 + cols]
            reg = 1e-3 * (q_rest[cols] - q[cols])
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(3), err - J @ reg) + reg
            q[cols] = np.clip(q[cols] + dq, lower[cols] + 0.05, upper[cols] - 0.05)
    return q


def camera_intrinsics(width: int = CAMERA_WIDTH, height: int = CAMERA_HEIGHT) -> np.ndarray:
    """Pinhole intrinsics of the head camera (the calibration a real Nao's camera comes with).

    OpenCV convention: pixel ``(u, v)`` with integer coordinates at pixel centres, ``v`` down.

    Args:
        width: image width [px].
        height: image height [px].

    Returns:
        ``K`` (3 x 3) [px].
    """
    f = 0.5 * height / math.tan(math.radians(CAMERA_FOVY_DEG) / 2)
    return np.array([[f, 0.0, 0.5 * width - 0.5], [0.0, f, 0.5 * height - 0.5], [0.0, 0.0, 1.0]])


CAMERA_CV_FROM_SITE = np.diag([1.0, -1.0, -1.0])
"""Rotation from the OpenCV camera frame (x right, y down, z forward) to the ``head_camera`` site's
frame (MuJoCo's camera convention: x right, y up, looking along -z)."""
