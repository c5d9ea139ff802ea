"""Scene builder: two Naos carrying the table in a room with obstacles (or one Nao alone).

The scene is generated as MJCF text (robots from ``envs.robot``) and compiled with
``MjModel.from_xml_string``: no file on disk, so parallel runs never mix configurations.

Collision bits: floor, walls and obstacles ``contype=1, conaffinity=0``; robot geoms ``contype=2,
conaffinity=1``; table geoms ``contype=4, conaffinity=1``. So robots and the table touch the floor,
walls and obstacles, but not each other (the hands are welded to the handles) and a robot has no
self-collision.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from envs import geometry as geo
from envs.errors import ConfigError, SceneError
from envs.robot import (
    ACTUATED_JOINT_NAMES,
    JOINT_NAMES,
    NaoModelOptions,
    nominal_posture,
    robot_actuators_xml,
    robot_body_xml,
    robot_defaults_xml,
    robot_equality_xml,
    robot_sensors_xml,
)

ROBOT_PREFIXES = ("r1/", "r2/")
"""Name prefixes of robot 1 (walks forward at the start) and robot 2 (faces it, walks backward)."""
TABLE_BODY = "table"
"""Name of the table body."""
FLOOR_KINDS = ("textured", "plain")
"""Valid values of ``SceneOptions.floor``."""
WALL_HEIGHT = 0.5
"""Height of the room's walls [m]."""
WALL_THICKNESS = 0.05
"""Thickness of the room's walls [m]."""


@dataclass(frozen=True)
class Box:
    """A box obstacle standing on the floor.

    Attributes:
        x: centre x [m].
        y: centre y [m].
        size_x: full extent along its own x axis [m].
        size_y: full extent along its own y axis [m].
        height: height [m].
        yaw: rotation about the vertical [rad].
    """

    x: float
    y: float
    size_x: float
    size_y: float
    height: float
    yaw: float = 0.0


@dataclass(frozen=True)
class Cylinder:
    """A cylinder obstacle standing on the floor.

    Attributes:
        x: centre x [m].
        y: centre y [m].
        radius: radius [m].
        height: height [m].
    """

    x: float
    y: float
    radius: float
    height: float


@dataclass(frozen=True)
class SceneOptions:
    """What the scene contains.

    Attributes:
        robots: 2 (the carrying pair) or 1 (a single Nao, for walking tests).
        table: include the table welded to the hands (requires ``robots == 2``).
        table_mass: table mass [kg].
        room: ``(x_min, y_min, x_max, y_max)`` of the walled room [m].
        walls: build the room's walls.
        obstacles: boxes and cylinders (any objects with the attributes of ``Box`` or
            ``Cylinder``, such as ``envs.maps`` obstacles).
        start: pose ``(x, y, yaw)`` of the table centre (the pair) or of the single robot's
            torso [m, rad].
        floor: ``"textured"`` (visual odometry works) or ``"plain"`` (it fails, as in the paper).
        timestep: physics step [s].
        weld_solref: ``(timeconst [s], dampratio)`` of the hand-to-handle welds.
        robot: servo and contact parameters of both robots.
        offscreen_size: largest offscreen render ``(width, height)`` [px].
    """

    robots: int = 2
    table: bool = True
    table_mass: float = geo.TABLE_DEFAULT_MASS
    room: tuple[float, float, float, float] = (-1.5, -1.5, 3.5, 1.5)
    walls: bool = True
    obstacles: tuple[Any, ...] = ()
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    floor: str = "textured"
    timestep: float = 0.002
    weld_solref: tuple[float, float] = (0.01, 1.0)
    robot: NaoModelOptions = field(default_factory=NaoModelOptions)
    offscreen_size: tuple[int, int] = (640, 480)

    def __post_init__(self) -> None:
        if self.robots not in (1, 2):
            raise SceneError(f"SceneOptions.robots must be 1 or 2, got {self.robots!r}")
        if self.table and self.robots != 2:
            raise SceneError("SceneOptions.table=True needs robots=2 (the table is carried by two)")
        if self.floor not in FLOOR_KINDS:
            raise SceneError(f"SceneOptions.floor must be one of {FLOOR_KINDS}, got {self.floor!r}")
        if not (self.table_mass > 0 and math.isfinite(self.table_mass)):
            raise SceneError(f"SceneOptions.table_mass must be > 0 kg, got {self.table_mass!r}")
        if not (0 < self.timestep <= 0.01):
            raise SceneError(f"SceneOptions.timestep must be in (0, 0.01] s, got {self.timestep!r}")
        x0, y0, x1, y1 = self.room
        if not (x1 > x0 and y1 > y0):
            raise SceneError(f"SceneOptions.room must be (x_min, y_min, x_max, y_max), got {self.room}")
        for i, ob in enumerate(self.obstacles):
            _check_obstacle(i, ob, self.room)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SceneOptions:
        """Builds options from a mapping, rejecting unknown keys.

        Args:
            values: option names and values.

        Returns:
            The options.

        Raises:
            ConfigError: a key that is not an option; the message lists the valid keys.
        """
        valid = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(values) - set(valid))
        if unknown:
            raise ConfigError(f"unknown scene option(s) {unknown}; valid options: {valid}")
        return cls(**values)


def _check_obstacle(index: int, ob: Any, room: tuple[float, float, float, float]) -> None:
    x0, y0, x1, y1 = room
    if hasattr(ob, "radius"):
        half = (ob.radius, ob.radius)
        sizes = (ob.radius, ob.height)
    elif hasattr(ob, "size_x"):
        c, s = abs(math.cos(ob.yaw)), abs(math.sin(ob.yaw))
        half = (0.5 * (c * ob.size_x + s * ob.size_y), 0.5 * (s * ob.size_x + c * ob.size_y))
        sizes = (ob.size_x, ob.size_y, ob.height)
    else:
        raise SceneError(
            f"obstacle {index} ({type(ob).__name__}) is neither a box (x, y, size_x, size_y, "
            "height, yaw) nor a cylinder (x, y, radius, height)"
        )
    if not all(math.isfinite(v) and v > 0 for v in sizes):
        raise SceneError(f"obstacle {index} has a non-positive or non-finite size: {ob}")
    if ob.x - half[0] < x0 or ob.x + half[0] > x1 or ob.y - half[1] < y0 or ob.y + half[1] > y1:
        raise SceneError(f"obstacle {index} {ob} lies (partly) outside the room {room}")


@dataclass(frozen=True)
class Scene:
    """A compiled scene and the indices a simulation needs.

    Attributes:
        options: what was built.
        xml: the generated MJCF.
        model: the compiled MuJoCo model.
        prefixes: robot name prefixes, robot 1 first.
        qpos_init: initial configuration (nominal posture at the start pose) [m, rad].
        joint_qpos: per robot, qpos addresses of the 26 joints (``JOINT_NAMES`` order).
        joint_dof: per robot, dof addresses of the 26 joints.
        actuated_qpos: per robot, qpos addresses of the 25 actuated joints.
        actuated_dof: per robot, dof addresses of the 25 actuated joints.
        actuators: per robot, actuator indices (``ACTUATED_JOINT_NAMES`` order).
        root_qpos: per robot, qpos address of the free joint.
        root_dof: per robot, dof address of the free joint.
        table_qpos: qpos address of the table's free joint (-1 without a table).
        weld_ids: equality ids of the four hand welds (r1 left, r1 right, r2 left, r2 right).
        robot_geoms: per robot, the ids of its geoms (for segmentation masks and contacts).
        table_geoms: ids of the table's geoms.
        obstacle_geoms: ids of the obstacle geoms (walls excluded), in obstacle order.
        wall_geoms: ids of the wall geoms.
        floor_geom: id of the floor geom.
    """

    options: SceneOptions
    xml: str
    model: Any
    prefixes: tuple[str, ...]
    qpos_init: np.ndarray
    joint_qpos: tuple[np.ndarray, ...]
    joint_dof: tuple[np.ndarray, ...]
    actuated_qpos: tuple[np.ndarray, ...]
    actuated_dof: tuple[np.ndarray, ...]
    actuators: tuple[np.ndarray, ...]
    root_qpos: tuple[int, ...]
    root_dof: tuple[int, ...]
    table_qpos: int
    weld_ids: tuple[int, ...]
    robot_geoms: tuple[np.ndarray, ...]
    table_geoms: np.ndarray
    obstacle_geoms: np.ndarray
    wall_geoms: np.ndarray
    floor_geom: int

    def reset(self, data: Any) -> None:
        """Puts ``data`` in the initial state: nominal posture, at rest, servos at the posture.

        Args:
            data: an ``mujoco.MjData`` of ``self.model``.
        """
        mujoco.mj_resetData(self.model, data)
        data.qpos[:] = self.qpos_init
        for i in range(len(self.prefixes)):
            data.ctrl[self.actuators[i]] = data.qpos[self.actuated_qpos[i]]
        mujoco.mj_forward(self.model, data)


def robot_start_poses(options: SceneOptions) -> list[tuple[float, float, float]]:
    """Torso poses ``(x, y, yaw)`` of the robots at the start.

    Args:
        options: the scene options (``start`` is the table centre for a pair).

    Returns:
        One pose per robot, robot 1 first [m, rad].
    """
    x, y, yaw = options.start
    if options.robots == 1:
        return [(x, y, yaw)]
    d = geo.PELVIS_TO_TABLE_CENTRE
    c, s = math.cos(yaw), math.sin(yaw)
    return [(x - d * c, y - d * s, yaw), (x + d * c, y + d * s, yaw + math.pi)]


def _floor_xml(options: SceneOptions) -> tuple[str, str]:
    x0, y0, x1, y1 = options.room
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    hx, hy = 0.5 * (x1 - x0) + 0.5, 0.5 * (y1 - y0) + 0.5
    if options.floor == "textured":
        asset = (
            '<texture name="floor_tex" type="2d" builtin="checker" rgb1="0.55 0.45 0.35" '
            'rgb2="0.35 0.3 0.25" mark="random" random="0.25" markrgb="0.95 0.95 0.9" '
            'width="512" height="512"/>\n'
            '    <material name="floor_mat" texture="floor_tex" texrepeat="6 6" texuniform="true"/>'
        )
    else:
        asset = '<material name="floor_mat" rgba="0.62 0.62 0.6 1"/>'
    geom = (
        f'<geom name="floor" type="plane" size="{hx:.4f} {hy:.4f} 0.05" pos="{cx:.4f} {cy:.4f} 0" '
        'material="floor_mat" contype="1" conaffinity="0" condim="3" friction="1 0.005 0.0001"/>'
    )
    return asset, geom


def _walls_xml(options: SceneOptions) -> list[str]:
    if not options.walls:
        return []
    x0, y0, x1, y1 = options.room
    t, h = WALL_THICKNESS, WALL_HEIGHT
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    hx, hy = 0.5 * (x1 - x0), 0.5 * (y1 - y0)
    walls = [
        (cx, y0 - t / 2, hx + t, t / 2),
        (cx, y1 + t / 2, hx + t, t / 2),
        (x0 - t / 2, cy, t / 2, hy),
        (x1 + t / 2, cy, t / 2, hy),
    ]
    return [
        f'<geom name="wall{i}" type="box" size="{sx:.4f} {sy:.4f} {h / 2}" pos="{x:.4f} {y:.4f} '
        f'{h / 2}" rgba="0.75 0.78 0.8 1" contype="1" conaffinity="0"/>'
        for i, (x, y, sx, sy) in enumerate(walls)
    ]


def _obstacles_xml(options: SceneOptions) -> list[str]:
    out = []
    for i, ob in enumerate(options.obstacles):
        if hasattr(ob, "radius"):
            geom = f'type="cylinder" size="{ob.radius:.4f} {ob.height / 2:.4f}"'
            quat = "1 0 0 0"
        else:
            geom = f'type="box" size="{ob.size_x / 2:.4f} {ob.size_y / 2:.4f} {ob.height / 2:.4f}"'
            quat = f"{math.cos(ob.yaw / 2):.9g} 0 0 {math.sin(ob.yaw / 2):.9g}"
        # Obstacles are mocap bodies so that the env can move one at a given time (a fault).
        out.append(
            f'<body name="obstacle{i}" mocap="true" pos="{ob.x:.4f} {ob.y:.4f} {ob.height / 2:.4f}" '
            f'quat="{quat}"><geom name="obstacle{i}" {geom} material="obstacle_mat" '
            'contype="1" conaffinity="0"/></body>'
        )
    return out


def _table_xml(options: SceneOptions, height: float) -> str:
    x, y, yaw = options.start
    top = (geo.TABLE_TOP_LENGTH / 2, geo.TABLE_TOP_WIDTH / 2, geo.TABLE_TOP_THICKNESS / 2)
    leg_x = geo.TABLE_TOP_LENGTH / 2 - 0.04
    leg_y = geo.TABLE_TOP_WIDTH / 2 - 0.04
    leg_half = geo.TABLE_LEG_LENGTH / 2
    leg_z = -top[2] - leg_half
    # Mass split: top 60 %, legs 8 % each, handles 4 % each.
    m = options.table_mass
    legs = "\n".join(
        f'      <geom name="table_leg{k}" type="cylinder" size="{geo.TABLE_LEG_RADIUS} {leg_half}" '
        f'pos="{sx * leg_x:.4f} {sy * leg_y:.4f} {leg_z:.4f}" mass="{0.08 * m:.6g}" class="table"/>'
        for k, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1)))
    )
    handle_half = geo.HAND_HALF_SPACING + 0.03
    handles = "\n".join(
        f'      <geom name="table_handle{k}" type="capsule" size="0.01 {handle_half:.4f}" '
        f'pos="{sx * geo.GRASP_HALF_LENGTH:.4f} 0 0" quat="0.7071068 0.7071068 0 0" '
        f'mass="{0.04 * m:.6g}" rgba="0.2 0.2 0.25 1" class="table"/>\n'
        f'      <geom name="table_bracket{k}" type="box" size="{geo.HANDLE_OFFSET / 2:.4f} 0.01 0.004" '
        f'pos="{sx * (geo.TABLE_TOP_LENGTH / 2 + geo.HANDLE_OFFSET / 2):.4f} 0 0" mass="0" '
        'rgba="0.2 0.2 0.25 1" contype="0" conaffinity="0"/>'
        for k, sx in enumerate((-1, 1))
    )
    quat = f"{math.cos(yaw / 2):.9g} 0 0 {math.sin(yaw / 2):.9g}"
    return f"""    <body name="{TABLE_BODY}" pos="{x:.6f} {y:.6f} {height:.6f}" quat="{quat}">
      <freejoint name="table_root"/>
      <geom name="table_top" type="box" size="{_f3(top)}" mass="{0.6 * m:.6g}" class="table"/>
{legs}
{handles}
      <site name="table_centre" pos="0 0 0" size="0.01"/>
      <site name="table_handle_r1" pos="{-geo.GRASP_HALF_LENGTH:.4f} 0 0" size="0.006"/>
      <site name="table_handle_r2" pos="{geo.GRASP_HALF_LENGTH:.4f} 0 0" size="0.006"/>
    </body>"""


def _f3(values: Any) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def build_scene(options: SceneOptions | None = None) -> Scene:
    """Generates and compiles the scene.

    Args:
        options: what the scene contains; defaults to ``SceneOptions()``.

    Returns:
        The compiled scene with its indices; its ``qpos_init`` has the welds satisfied.

    Raises:
        SceneError: invalid options (raised by ``SceneOptions``).
    """
    opts = options or SceneOptions()
    posture = nominal_posture()
    prefixes = ROBOT_PREFIXES[: opts.robots]
    poses = robot_start_poses(opts)
    torso_z = _standing_torso_height(posture)
    floor_asset, floor_geom = _floor_xml(opts)
    x0, y0, x1, y1 = opts.room
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    cam_z = 1.1 * max(x1 - x0, (y1 - y0) * 4 / 3) / 2 / math.tan(math.radians(30))
    bodies = "\n".join(
        robot_body_xml(p, opts.robot, pos=(px, py, torso_z + 0.002), yaw=pyaw)
        for p, (px, py, pyaw) in zip(prefixes, poses, strict=True)
    )
    hand_z = _grasp_height(posture) + torso_z + 0.002
    welds = ""
    if opts.table:
        sr = f"{opts.weld_solref[0]:.6g} {opts.weld_solref[1]:.6g}"
        welds = "\n".join(
            f'    <weld name="{p}{side}_weld" body1="{TABLE_BODY}" body2="{p}{side}_gripper" solref="{sr}"/>'
            for p in prefixes
            for side in ("l", "r")
        )
    w, h = opts.offscreen_size
    xml = f"""<mujoco model="cotransport">
  <compiler angle="radian" inertiafromgeom="auto" autolimits="true"/>
  <option timestep="{opts.timestep}" integrator="implicitfast" cone="pyramidal"/>
  <visual>
    <global offwidth="{w}" offheight="{h}"/>
    <quality shadowsize="0" offsamples="0" numslices="12" numstacks="8"/>
    <map znear="0.01" zfar="50"/>
  </visual>
  <default>{robot_defaults_xml(opts.robot)}
    <default class="table">
      <geom contype="4" conaffinity="1" condim="3" rgba="0.55 0.35 0.2 1"/>
    </default>
  </default>
  <asset>
    {floor_asset}
    <material name="obstacle_mat" rgba="0.25 0.45 0.75 1"/>
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="0 0 -1" diffuse="0.7 0.7 0.7"
           ambient="0.3 0.3 0.3" castshadow="false"/>
    <light name="fill" pos="{cx:.3f} {cy:.3f} 3" dir="0 0 -1" diffuse="0.3 0.3 0.3"
           castshadow="false"/>
    <camera name="overview" pos="{cx:.4f} {cy:.4f} {cam_z:.4f}" xyaxes="1 0 0 0 1 0" fovy="60"/>
    {floor_geom}
    {chr(10).join("    " + wl for wl in _walls_xml(opts))}
    {chr(10).join("    " + ob for ob in _obstacles_xml(opts))}
{bodies}
{_table_xml(opts, hand_z) if opts.table else ""}
  </worldbody>
  <equality>
{chr(10).join(robot_equality_xml(p) for p in prefixes)}
{welds}
  </equality>
  <actuator>
{chr(10).join(robot_actuators_xml(p, opts.robot) for p in prefixes)}
  </actuator>
  <sensor>
{chr(10).join(robot_sensors_xml(p) for p in prefixes)}
  </sensor>
</mujoco>"""
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:  # MuJoCo's compiler error: a bug in the generator, not user input
        raise SceneError(f"MuJoCo could not compile the generated scene: {exc}") from exc
    return _index_scene(opts, xml, model, prefixes, posture)


def _grasp_height(posture: np.ndarray) -> float:
    """Height of the grasp sites above the torso frame in the nominal posture [m]."""
    model, data = _standalone(posture)
    return float(data.site("l_grasp").xpos[2] - data.xpos[1][2])


def _standing_torso_height(posture: np.ndarray) -> float:
    """Height of the torso frame above the soles in the nominal posture [m]."""
    model, data = _standalone(posture)
    return float(data.xpos[1][2] - data.site("l_sole").xpos[2])


def _standalone(posture: np.ndarray) -> tuple[Any, Any]:
    from envs.robot import standalone_robot_mjcf

    model = mujoco.MjModel.from_xml_string(standalone_robot_mjcf())
    data = mujoco.MjData(model)
    data.qpos[3] = 1.0
    data.qpos[7:] = posture
    mujoco.mj_kinematics(model, data)
    return model, data


def _index_scene(
    opts: SceneOptions, xml: str, model: Any, prefixes: tuple[str, ...], posture: np.ndarray
) -> Scene:
    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    joint_qpos, joint_dof, act_qpos, act_dof, actuators, root_qpos, root_dof, geoms = (
        [], [], [], [], [], [], [], []
    )  # fmt: skip
    for p in prefixes:
        ids = [jid(p + n) for n in JOINT_NAMES]
        joint_qpos.append(np.array([model.jnt_qposadr[i] for i in ids]))
        joint_dof.append(np.array([model.jnt_dofadr[i] for i in ids]))
        aids = [jid(p + n) for n in ACTUATED_JOINT_NAMES]
        act_qpos.append(np.array([model.jnt_qposadr[i] for i in aids]))
        act_dof.append(np.array([model.jnt_dofadr[i] for i in aids]))
        actuators.append(
            np.array(
                [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, p + n) for n in ACTUATED_JOINT_NAMES]
            )
        )
        root = jid(p + "root")
        root_qpos.append(int(model.jnt_qposadr[root]))
        root_dof.append(int(model.jnt_dofadr[root]))
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in model.geom_bodyid]
        geoms.append(np.array([g for g, n in enumerate(names) if n.startswith(p)]))
    geom_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(model.ngeom)]
    table_geoms = np.array([g for g, n in enumerate(geom_names) if n.startswith("table_")], dtype=int)
    obstacle_geoms = np.array(
        [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle{i}")
            for i in range(len(opts.obstacles))
        ],
        dtype=int,
    )
    wall_geoms = np.array([g for g, n in enumerate(geom_names) if n.startswith("wall")], dtype=int)
    table_qpos = int(model.jnt_qposadr[jid("table_root")]) if opts.table else -1

    qpos = model.qpos0.copy()
    for i in range(len(prefixes)):
        qpos[joint_qpos[i]] = posture
    weld_ids: list[int] = []
    if opts.table:
        weld_ids = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"{p}{s}_weld")
            for p in prefixes
            for s in ("l", "r")
        ]
        _set_weld_relposes(model, qpos, weld_ids)
    return Scene(
        options=opts,
        xml=xml,
        model=model,
        prefixes=prefixes,
        qpos_init=qpos,
        joint_qpos=tuple(joint_qpos),
        joint_dof=tuple(joint_dof),
        actuated_qpos=tuple(act_qpos),
        actuated_dof=tuple(act_dof),
        actuators=tuple(actuators),
        root_qpos=tuple(root_qpos),
        root_dof=tuple(root_dof),
        table_qpos=table_qpos,
        weld_ids=tuple(weld_ids),
        robot_geoms=tuple(geoms),
        table_geoms=table_geoms,
        obstacle_geoms=obstacle_geoms,
        wall_geoms=wall_geoms,
        floor_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor"),
    )


def _set_weld_relposes(model: Any, qpos: np.ndarray, weld_ids: list[int]) -> None:
    """Writes each weld's relative pose from the actual starting configuration (NOTES.md)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    for eq in weld_ids:
        b1, b2 = model.eq_obj1id[eq], model.eq_obj2id[eq]
        # The weld holds body2's pose in body1's frame at relpose; the anchor is body2's origin.
        rot1 = data.xmat[b1].reshape(3, 3)
        rel_pos = rot1.T @ (data.xpos[b2] - data.xpos[b1])
        q1_inv = np.zeros(4)
        mujoco.mju_negQuat(q1_inv, data.xquat[b1])
        rel_quat = np.zeros(4)
        mujoco.mju_mulQuat(rel_quat, q1_inv, data.xquat[b2])
        model.eq_data[eq, 0:3] = 0.0
        model.eq_data[eq, 3:6] = rel_pos
        model.eq_data[eq, 6:10] = rel_quat
        model.eq_data[eq, 10] = 1.0


def weld_residuals(scene: Scene, data: Any) -> np.ndarray:
    """Position error of each hand weld: gripper origin against its place on the handle [m].

    Args:
        scene: the scene.
        data: its ``MjData`` after kinematics.

    Returns:
        One distance per weld (``scene.weld_ids`` order).
    """
    model = scene.model
    out = np.zeros(len(scene.weld_ids))
    for k, eq in enumerate(scene.weld_ids):
        b1, b2 = model.eq_obj1id[eq], model.eq_obj2id[eq]
        want = data.xpos[b1] + data.xmat[b1].reshape(3, 3) @ model.eq_data[eq, 3:6]
        out[k] = float(np.linalg.norm(data.xpos[b2] - want))
    return out
