"""Scene builder: two Naos carrying the table in a room with obstacles (or one Nao alone).

The scene is generated as MJCF text (robots from ``envs.robot``) and compiled with
``MjModel.from_xml_string``: no file on disk, so parallel runs never mix configurations.

Collision bits: floor, walls and obstacles ``contype=1, conaffinity=0``; robot geoms ``contype=2,
conaffinity=1``; table geoms ``contype=4, conaffinity=1``. So robots and the table touch the floor,
walls and obstacles, but not each other (the hands are welded to the handles) and a robot has no
self-collision.

The module is split by concern: ``envs.scene_options`` (what a scene contains), ``envs.scene_xml``
(the MJCF text), ``envs.scene_welds`` (the hand welds); this module compiles and indexes the scene
and re-exports the public names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from envs import geometry as geo
from envs.errors import SceneError
from envs.robot import nominal_posture
from envs.robot_description import ACTUATED_JOINT_NAMES, JOINT_NAMES
from envs.robot_mjcf import standalone_robot_mjcf
from envs.scene_options import FLOOR_KINDS, Box, Cylinder, SceneOptions
from envs.scene_welds import set_weld_relposes, weld_anchors, weld_gap_sensors, weld_gaps, weld_residuals
from envs.scene_xml import (
    CLUTTER_TEXTURE_SIZE,
    FLOOR_GRID,
    FLOOR_TEXTURE,
    TABLE_BODY,
    WALL_HEIGHT,
    WALL_THICKNESS,
    WELD_GAP_SENSOR,
    scene_mjcf,
)

__all__ = [
    "CLUTTER_TEXTURE_SIZE",
    "FLOOR_GRID",
    "FLOOR_KINDS",
    "FLOOR_TEXTURE",
    "ROBOT_PREFIXES",
    "TABLE_BODY",
    "WALL_HEIGHT",
    "WALL_THICKNESS",
    "WELD_GAP_SENSOR",
    "Box",
    "Cylinder",
    "Scene",
    "SceneOptions",
    "build_scene",
    "robot_start_poses",
    "weld_anchors",
    "weld_gap_sensors",
    "weld_gaps",
    "weld_residuals",
]

ROBOT_PREFIXES = ("r1/", "r2/")
"""Name prefixes of robot 1 (walks forward at the start) and robot 2 (faces it, walks backward)."""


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
    torso_z = _standing_torso_height(posture)
    hand_z = _grasp_height(posture) + torso_z + 0.002
    xml = scene_mjcf(opts, prefixes, robot_start_poses(opts), torso_z, hand_z)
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
    model = mujoco.MjModel.from_xml_string(standalone_robot_mjcf())
    data = mujoco.MjData(model)
    data.qpos[3] = 1.0
    data.qpos[7:] = posture
    mujoco.mj_kinematics(model, data)
    return model, data


def _index_scene(
    opts: SceneOptions, xml: str, model: Any, prefixes: tuple[str, ...], posture: np.ndarray
) -> Scene:
    robots = [_robot_indices(model, p) for p in prefixes]
    per_robot = {key: tuple(r[key] for r in robots) for key in robots[0]}
    table_geoms, obstacle_geoms, wall_geoms = _world_geoms(model, opts)
    table_qpos = int(model.jnt_qposadr[_joint_id(model, "table_root")]) if opts.table else -1

    qpos = model.qpos0.copy()
    for i in range(len(prefixes)):
        qpos[per_robot["joint_qpos"][i]] = posture
    weld_ids: list[int] = []
    if opts.table:
        weld_ids = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"{p}{s}_weld")
            for p in prefixes
            for s in ("l", "r")
        ]
        set_weld_relposes(model, qpos, weld_ids)
    return Scene(
        options=opts,
        xml=xml,
        model=model,
        prefixes=prefixes,
        qpos_init=qpos,
        **per_robot,
        table_qpos=table_qpos,
        weld_ids=tuple(weld_ids),
        table_geoms=table_geoms,
        obstacle_geoms=obstacle_geoms,
        wall_geoms=wall_geoms,
        floor_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor"),
    )


def _joint_id(model: Any, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)


def _robot_indices(model: Any, p: str) -> dict[str, Any]:
    """One robot's addresses (``Scene``'s per-robot fields) from its name prefix ``p``."""
    ids = [_joint_id(model, p + n) for n in JOINT_NAMES]
    aids = [_joint_id(model, p + n) for n in ACTUATED_JOINT_NAMES]
    root = _joint_id(model, p + "root")
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in model.geom_bodyid]
    return {
        "joint_qpos": np.array([model.jnt_qposadr[i] for i in ids]),
        "joint_dof": np.array([model.jnt_dofadr[i] for i in ids]),
        "actuated_qpos": np.array([model.jnt_qposadr[i] for i in aids]),
        "actuated_dof": np.array([model.jnt_dofadr[i] for i in aids]),
        "actuators": np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, p + n) for n in ACTUATED_JOINT_NAMES]
        ),
        "root_qpos": int(model.jnt_qposadr[root]),
        "root_dof": int(model.jnt_dofadr[root]),
        "robot_geoms": np.array([g for g, n in enumerate(names) if n.startswith(p)]),
    }


def _world_geoms(model: Any, opts: SceneOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ids of the table's, the obstacles' (in obstacle order) and the walls' geoms."""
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
    return table_geoms, obstacle_geoms, wall_geoms
