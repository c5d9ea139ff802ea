"""What a real Nao senses: leg odometry from its encoders and FSRs, and its head RGB-D camera.

Planar poses are ``(x, y, yaw)`` arrays [m, m, rad].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from envs.robot import JOINT_NAMES, standalone_robot_mjcf


def wrap_angle(a: float | np.ndarray) -> Any:
    """Wraps an angle to ``[-pi, pi)`` [rad] (floats stay floats, arrays stay arrays)."""
    if isinstance(a, float | int):
        return (a + math.pi) % _TWO_PI - math.pi
    return (np.asarray(a) + np.pi) % _TWO_PI - np.pi


_TWO_PI = 2.0 * math.pi
_CAT_ALL = mujoco.mjtCatBit.mjCAT_ALL


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Planar pose composition ``a * b`` (``b`` expressed in ``a``'s frame)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    c, s = math.cos(a2), math.sin(a2)
    return np.array([a0 + c * b0 - s * b1, a1 + s * b0 + c * b1, wrap_angle(a2 + b2)])


def inverse(a: np.ndarray) -> np.ndarray:
    """Inverse of a planar pose."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    c, s = math.cos(a2), math.sin(a2)
    return np.array([-c * a0 - s * a1, s * a0 - c * a1, wrap_angle(-a2)])


def relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose of ``b`` in ``a``'s frame: ``a^-1 * b``."""
    return compose(inverse(a), b)


def planar_from_matrix(pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Projects a 3-D pose onto the floor: ``(x, y, yaw of the x axis)``."""
    return np.array([float(pos[0]), float(pos[1]), math.atan2(rot[1, 0], rot[0, 0])])


class LegKinematics:
    """Forward kinematics of one Nao from its encoders (a private MuJoCo model, no simulation)."""

    def __init__(self) -> None:
        self._model = _kinematic_model()
        self._data = mujoco.MjData(self._model)
        self._data.qpos[3] = 1.0
        self._soles = (self._model.site("l_sole").id, self._model.site("r_sole").id)
        left, right = self._soles
        step = right - left
        self._pick: Any = slice(left, right + 1, step) if step > 0 else np.array(self._soles)
        # Views into the private MjData (they stay valid: its arrays never move).
        self._qpos = self._data.qpos[7:]
        self._site_xpos = self._data.site_xpos
        self._site_xmat = self._data.site_xmat

    def torso_in_soles(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Planar pose of the torso in each sole's frame.

        Args:
            joints: the 26 joint angles (``JOINT_NAMES`` order) [rad].

        Returns:
            ``(torso in left sole, torso in right sole)`` planar poses.
        """
        left, right = self.torso_in_soles_tuple(joints)
        return np.array(left), np.array(right)

    def torso_in_soles_tuple(self, joints: np.ndarray) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``torso_in_soles`` as plain float tuples (the env's per-tick path: no small arrays)."""
        self._qpos[:] = joints
        mujoco.mj_kinematics(self._model, self._data)
        (lx, ly, _), (rx, ry, _) = self._site_xpos[self._pick].tolist()
        lrot, rrot = self._site_xmat[self._pick].tolist()
        return (
            inverse_floats(lx, ly, math.atan2(lrot[3], lrot[0])),
            inverse_floats(rx, ry, math.atan2(rrot[3], rrot[0])),
        )


def wrap_float(a: float) -> float:
    """``wrap_angle`` of a float (the same operations, so the same bits)."""
    return (a + math.pi) % _TWO_PI - math.pi


def inverse_floats(a0: float, a1: float, a2: float) -> tuple[float, float, float]:
    """``inverse`` of the planar pose ``(a0, a1, a2)`` on floats (the same operations, so the same bits)."""
    c, s = math.cos(a2), math.sin(a2)
    return (-c * a0 - s * a1, s * a0 - c * a1, wrap_float(-a2))


def compose_floats(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float]:
    """``compose`` on float triples (the same operations, so the same bits)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    c, s = math.cos(a2), math.sin(a2)
    return (a0 + c * b0 - s * b1, a1 + s * b0 + c * b1, wrap_float(a2 + b2))


_KIN_MODEL: list[Any] = []


def _kinematic_model() -> Any:
    if not _KIN_MODEL:
        _KIN_MODEL.append(mujoco.MjModel.from_xml_string(standalone_robot_mjcf()))
    return _KIN_MODEL[0]


class LegOdometry:
    """Firmware-style odometry: dead reckoning of the torso through the support foot.

    The support foot is the one whose FSRs carry more weight (with hysteresis). Its pose in the
    odometry frame is frozen while it supports; the torso pose follows from the encoders. Sliding
    feet are invisible to it and leg flexibility makes it drift, as on the real robot.

    Args:
        switch_ratio: the other foot becomes the support when it carries this many times the load
            of the current one [-].
    """

    def __init__(self, switch_ratio: float = 1.5) -> None:
        self.switch_ratio = switch_ratio
        self._kin = LegKinematics()
        self.kinematics = self._kin
        """The encoder kinematics this odometry integrates."""
        self.support = 0
        self._foot: tuple[float, ...] = (0.0, 0.0, 0.0)
        self._pose: tuple[float, ...] = (0.0, 0.0, 0.0)

    @property
    def pose(self) -> np.ndarray:
        """The torso pose in the odometry frame (a copy)."""
        return np.array(self._pose)

    def reset(self, joints: np.ndarray) -> np.ndarray:
        """Starts the odometry frame at the current torso pose.

        Args:
            joints: the 26 joint angles [rad].

        Returns:
            The torso pose in the odometry frame (zero).
        """
        return np.array(self.reset_tuple(self._kin.torso_in_soles_tuple(joints)))

    def update(self, joints: np.ndarray, left_force: float, right_force: float) -> np.ndarray:
        """Advances the odometry by one tick.

        Args:
            joints: the 26 measured joint angles [rad].
            left_force: total FSR force under the left foot [N].
            right_force: total FSR force under the right foot [N].

        Returns:
            The torso pose in the odometry frame.
        """
        in_soles = self._kin.torso_in_soles_tuple(joints)
        return np.array(self.update_tuple(in_soles, left_force, right_force))

    def reset_tuple(self, in_soles: tuple[tuple[float, ...], tuple[float, ...]]) -> tuple[float, ...]:
        """``reset`` from ``LegKinematics.torso_in_soles_tuple`` output (the env's fast path)."""
        self.support = 0
        self._pose = (0.0, 0.0, 0.0)
        self._foot = compose_floats(self._pose, inverse_floats(*in_soles[self.support]))
        return self._pose

    def update_tuple(
        self, in_soles: tuple[tuple[float, ...], tuple[float, ...]], left_force: float, right_force: float
    ) -> tuple[float, ...]:
        """``update`` from ``LegKinematics.torso_in_soles_tuple`` output (the env's fast path)."""
        forces = (left_force, right_force)
        support = self.support
        other = 1 - support
        if forces[other] > self.switch_ratio * forces[support] + 1e-6:
            # Hand the odometry over to the new support foot at the current torso pose.
            self._foot = compose_floats(self._pose, inverse_floats(*in_soles[other]))
            self.support = support = other
        self._pose = compose_floats(self._foot, in_soles[support])
        return self._pose


@dataclass(frozen=True)
class CameraFrame:
    """One RGB-D frame.

    Attributes:
        rgb: colour image (H, W, 3) uint8.
        depth: depth along the optical axis (H, W) float32 [m]; 0 where there is no return.
    """

    rgb: np.ndarray
    depth: np.ndarray


class CameraRig:
    """Offscreen renderer for the head cameras and the overview: RGB and depth in one pass.

    Args:
        model: the scene's MuJoCo model (its offscreen buffer bounds the image size).
        width: largest image width this rig renders [px].
        height: largest image height this rig renders [px].
    """

    def __init__(self, model: Any, width: int, height: int) -> None:
        self._model = model
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        extent = model.stat.extent
        self._near = model.vis.map.znear * extent
        self._far = model.vis.map.zfar * extent
        self._rgbd_shape: tuple[int, int] = (0, 0)
        self._rgb_buf = np.empty((0, 0, 3), dtype=np.uint8)
        self._z_buf = np.empty((0, 0), dtype=np.float32)

    def render(
        self, data: Any, camera: int | Any, width: int, height: int, depth: bool = True
    ) -> CameraFrame:
        """Renders one camera.

        Args:
            data: the simulation state.
            camera: a fixed camera id, or an ``mujoco.MjvCamera`` (free camera).
            width: image width [px].
            height: image height [px].
            depth: also read the depth buffer.

        Returns:
            The frame (depth is empty when not requested).
        """
        self._gl.make_current()
        if isinstance(camera, mujoco.MjvCamera):
            cam = camera
        else:
            cam = self._camera
            cam.fixedcamid = int(camera)
        mujoco.mjv_updateScene(
            self._model, data, self._option, self._perturb, cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        viewport = mujoco.MjrRect(0, 0, width, height)
        mujoco.mjr_render(viewport, self._scene, self._context)
        rgb = np.empty((height, width, 3), dtype=np.uint8)
        if depth:
            zbuf = np.empty((height, width), dtype=np.float32)
            mujoco.mjr_readPixels(rgb, zbuf, viewport, self._context)
            near, far = self._near, self._far
            metric = near / (1.0 - zbuf[::-1] * (1.0 - near / far))
            return CameraFrame(rgb=rgb[::-1].copy(), depth=metric.astype(np.float32))
        mujoco.mjr_readPixels(rgb, None, viewport, self._context)
        return CameraFrame(rgb=rgb[::-1].copy(), depth=np.zeros((0, 0), np.float32))

    def render_rgbd(
        self, data: Any, cameras: Sequence[int], width: int, height: int
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Renders several fixed cameras at the same instant: RGB and metric depth of each.

        The scene is updated once (only the camera changes between the views), the views are
        drawn side by side into the offscreen buffer and read back with one ``mjr_readPixels``;
        the depth conversion runs in place in a buffer kept between calls. Each returned image is
        a fresh array (nothing returned is written again by a later call).

        Args:
            data: the simulation state.
            cameras: fixed camera ids.
            width: image width of every view [px].
            height: image height of every view [px].

        Returns:
            Per camera ``(rgb (H, W, 3) uint8, depth (H, W) float32 [m])``, top row first.
        """
        self._gl.make_current()
        k = len(cameras)
        ctx = self._context
        per_row = max(1, min(k, ctx.offWidth // width)) if height <= ctx.offHeight else 1
        cam = self._camera
        out: list[tuple[np.ndarray, np.ndarray]] = []
        for first in range(0, k, per_row):
            batch = cameras[first : first + per_row]
            shape = (height, width * len(batch))
            if self._rgbd_shape != shape:
                self._rgb_buf = np.empty((*shape, 3), dtype=np.uint8)
                self._z_buf = np.empty(shape, dtype=np.float32)
                self._rgbd_shape = shape
            for j, camera in enumerate(batch):
                cam.fixedcamid = int(camera)
                if first == 0 and j == 0:
                    mujoco.mjv_updateScene(
                        self._model, data, self._option, self._perturb, cam, _CAT_ALL, self._scene
                    )
                else:  # same instant: the geoms stay; the viewpoint and the headlight move
                    mujoco.mjv_updateCamera(self._model, data, cam, self._scene)
                    mujoco.mjv_makeLights(self._model, data, self._scene)
                mujoco.mjr_render(mujoco.MjrRect(j * width, 0, width, height), self._scene, ctx)
            rgb, z = self._rgb_buf, self._z_buf
            mujoco.mjr_readPixels(rgb, z, mujoco.MjrRect(0, 0, shape[1], height), ctx)
            # OpenGL depth in [0, 1] to distance along the optical axis [m], in place (float32).
            near, far = self._near, self._far
            np.multiply(z, 1.0 - near / far, out=z)
            np.subtract(1.0, z, out=z)
            np.divide(near, z, out=z)
            for j in range(len(batch)):
                cols = slice(j * width, (j + 1) * width)
                out.append((rgb[::-1, cols].copy(), z[::-1, cols].copy()))
        return out

    def segmentation(self, data: Any, camera: int, width: int, height: int) -> np.ndarray:
        """Renders the geom id seen at each pixel (-1 for none).

        Args:
            data: the simulation state.
            camera: fixed camera id.
            width: image width [px].
            height: image height [px].

        Returns:
            (H, W) int32 geom ids.
        """
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            self._gl.make_current()
            self._camera.fixedcamid = int(camera)
            mujoco.mjv_updateScene(
                self._model, data, self._option, self._perturb, self._camera,
                mujoco.mjtCatBit.mjCAT_ALL, self._scene,
            )  # fmt: skip
            viewport = mujoco.MjrRect(0, 0, width, height)
            mujoco.mjr_render(viewport, self._scene, self._context)
            rgb = np.empty((height, width, 3), dtype=np.uint8)
            mujoco.mjr_readPixels(rgb, None, viewport, self._context)
        finally:
            self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
            self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        ids = rgb[::-1].astype(np.int32)
        seg = ids[..., 0] + ids[..., 1] * 256 + ids[..., 2] * 65536 - 1
        out = np.full(seg.shape, -1, dtype=np.int32)
        valid = (seg >= 0) & (seg < self._scene.ngeom)
        objid = np.array([self._scene.geoms[i].objid for i in range(self._scene.ngeom)], dtype=np.int32)
        objtype = np.array([self._scene.geoms[i].objtype for i in range(self._scene.ngeom)], dtype=np.int32)
        is_geom = objtype == int(mujoco.mjtObj.mjOBJ_GEOM)
        sel = seg[valid]
        out[valid] = np.where(is_geom[sel], objid[sel], -1)
        return out

    def close(self) -> None:
        """Frees the GL context."""
        if self._gl is not None:
            self._context.free()
            self._gl.free()
            self._gl = None


def joints_to_full(actuated: np.ndarray) -> np.ndarray:
    """Expands 25 actuated joint values to the 26 joints (RHipYawPitch = LHipYawPitch).

    Args:
        actuated: values in ``ACTUATED_JOINT_NAMES`` order.

    Returns:
        Values in ``JOINT_NAMES`` order.
    """
    full = np.empty(len(JOINT_NAMES))
    full[:8] = actuated[:8]
    full[8] = actuated[2]
    full[9:] = actuated[8:]
    return full
