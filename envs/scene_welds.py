"""The hand-to-handle welds of a scene: their relative poses at the start, and their gaps.

``weld_residuals`` measures each weld in the world frame from the kinematics; ``weld_gaps`` reads
the same distances from the weld-gap sensors (``envs.scene_xml``) every tick, without kinematics in
Python.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from envs.scene_xml import WELD_GAP_SENSOR

if TYPE_CHECKING:
    from envs.scene import Scene


def set_weld_relposes(model: Any, qpos: np.ndarray, weld_ids: list[int]) -> None:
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


def weld_anchors(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The hand welds' bodies and anchors, for ``weld_residuals`` called every tick.

    Args:
        scene: the scene.

    Returns:
        ``(body1 ids, body2 ids, body2's origin in body1's frame (k, 3))``, ``scene.weld_ids`` order.
    """
    model = scene.model
    welds = list(scene.weld_ids)
    return model.eq_obj1id[welds].copy(), model.eq_obj2id[welds].copy(), model.eq_data[welds, 3:6].copy()


def weld_residuals(
    scene: Scene, data: Any, anchors: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """Position error of each hand weld: gripper origin against its place on the handle [m].

    Args:
        scene: the scene.
        data: its ``MjData`` after kinematics.
        anchors: ``weld_anchors(scene)``, computed once (read from the model when omitted).

    Returns:
        One distance per weld (``scene.weld_ids`` order).
    """
    if not scene.weld_ids:
        return np.zeros(0)
    b1, b2, anchor = weld_anchors(scene) if anchors is None else anchors
    rot = data.xmat[b1].reshape(-1, 3, 3)
    want = data.xpos[b1] + np.einsum("kij,kj->ki", rot, anchor)
    return np.sqrt(((data.xpos[b2] - want) ** 2).sum(axis=1))


def weld_gap_sensors(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Where the hand welds' gaps are read in ``sensordata`` (for ``weld_gaps``, every tick).

    Args:
        scene: the scene (with the table).

    Returns:
        ``(sensordata indices (k, 3), the welds' anchors in the table frame (k, 3))``, in
        ``scene.weld_ids`` order.
    """
    model = scene.model
    adr = [
        int(model.sensor_adr[model.sensor(f"{p}{side}{WELD_GAP_SENSOR}").id])
        for p in scene.prefixes
        for side in ("l", "r")
    ]
    return np.array(adr)[:, None] + np.arange(3), weld_anchors(scene)[2]


def weld_gaps(data: Any, sensors: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The hand welds' gaps from the sensors of the last ``mj_forward``/``mj_step`` [m].

    The same distances as ``weld_residuals`` (measured in the table's frame instead of the
    world's), without kinematics in Python.

    Args:
        data: the simulation state (its ``sensordata`` current).
        sensors: ``weld_gap_sensors(scene)``.

    Returns:
        One distance per weld (``scene.weld_ids`` order).
    """
    index, anchor = sensors
    gap = data.sensordata[index] - anchor
    return np.sqrt((gap * gap).sum(axis=1))
