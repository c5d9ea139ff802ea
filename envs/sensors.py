"""What a real Nao senses: leg odometry from its encoders and FSRs, and its head RGB-D camera.

Planar poses are ``(x, y, yaw)`` arrays [m, m, rad].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numba import njit

from envs.robot import JOINT_NAMES, standalone_robot_mjcf
from envs.se2 import compose_floats, inverse_floats

_TWO_PI = 2.0 * math.pi
_CAT_ALL = mujoco.mjtCatBit.mjCAT_ALL
_CAT_STATIC = mujoco.mjtCatBit.mjCAT_STATIC
_CAT_MOVING = int(_CAT_ALL) & ~int(_CAT_STATIC)  # dynamic bodies and decor
_OFFSCREEN = mujoco.mjtFramebuffer.mjFB_OFFSCREEN
_CULL_GROUP = 5  # a geom group the head-camera views never show
CULL_MARGIN = 0.01
"""Margin added to a geom's bounding radius before it is culled from a head view [m]."""
_RND = mujoco.mjtRndFlag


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


_KIN_MODEL: list[Any] = []


def _kinematic_model() -> Any:
    if not _KIN_MODEL:
        _KIN_MODEL.append(mujoco.MjModel.from_xml_string(standalone_robot_mjcf()))
    return _KIN_MODEL[0]


SWITCH_RATIO = 1.5
"""The leg odometry's support hysteresis: the other foot takes over at this load ratio [-]."""


class LegOdometry:
    """Firmware-style odometry: dead reckoning of the torso through the support foot.

    The support foot is the one whose FSRs carry more weight (with hysteresis). Its pose in the
    odometry frame is frozen while it supports; the torso pose follows from the encoders. Sliding
    feet are invisible to it and leg flexibility makes it drift, as on the real robot.

    Args:
        switch_ratio: the other foot becomes the support when it carries this many times the load
            of the current one [-].
    """

    def __init__(self, switch_ratio: float = SWITCH_RATIO) -> None:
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


def _head_scene(model: Any) -> Any:
    """An ``MjvScene`` with the render effects the scene does not use turned off (for llvmpipe)."""
    scene = mujoco.MjvScene(model, maxgeom=2000)
    for flag in (_RND.mjRND_SHADOW, _RND.mjRND_REFLECTION, _RND.mjRND_SKYBOX, _RND.mjRND_HAZE):
        scene.flags[int(flag)] = 0
    scene.flags[int(_RND.mjRND_FOG)] = 0
    return scene


def _sized_context(model: Any, width: int, height: int) -> Any:
    """An ``MjrContext`` (in the current GL context) whose offscreen buffer is ``width x height`` [px]."""
    visual = model.vis.global_
    size = (visual.offwidth, visual.offheight)
    visual.offwidth, visual.offheight = width, height
    try:
        return mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
    finally:
        visual.offwidth, visual.offheight = size


def _draw_rgbd(
    scene: Any, ctx: Any, rect: Any, rgb: np.ndarray, z: np.ndarray, near: float, far: float
) -> tuple[np.ndarray, np.ndarray]:
    """Draws a filled scene into ``ctx``'s offscreen buffer, reads it back and converts it.

    Args:
        scene: the view's ``MjvScene`` (already updated).
        ctx: an ``MjrContext`` whose offscreen buffer is bound, in the current GL context.
        rect: the viewport (the whole buffer).
        rgb: (H, W, 3) uint8 read-back buffer (overwritten).
        z: (H, W) float32 read-back buffer (overwritten).
        near: near clipping distance [m].
        far: far clipping distance [m].

    Returns:
        ``(rgb, depth [m])``, fresh arrays, top row first.
    """
    mujoco.mjr_render(rect, scene, ctx)
    mujoco.mjr_readPixels(rgb, z, rect, ctx)
    # OpenGL depth in [0, 1] to distance along the optical axis [m], flipped to top row first,
    # in one fresh float32 array.
    depth = np.multiply(z[::-1], 1.0 - near / far)
    np.subtract(1.0, depth, out=depth)
    np.divide(near, depth, out=depth)
    return rgb[::-1].copy(), depth


class CameraRig:
    """Offscreen renderer for the head cameras and the overview: RGB and depth in one pass.

    Args:
        model: the scene's MuJoCo model (its offscreen buffer bounds the image size).
        width: largest image width this rig renders [px].
        height: largest image height this rig renders [px].

    Attributes:
        cull: leave the geoms outside a head view's frustum out of its drawing (``render_rgbd``;
            the images are the same either way, culling only saves llvmpipe vertex work).
    """

    def __init__(self, model: Any, width: int, height: int) -> None:
        self._model = model
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        self._scene = _head_scene(model)
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._option = mujoco.MjvOption()
        # The head cameras see what a real camera sees: no sites (decor markers), and no effects
        # the scene does not use (shadows, reflections, skybox, haze, fog) left on for llvmpipe.
        self._sensor_option = mujoco.MjvOption()
        self._sensor_option.sitegroup[:] = 0
        self._sensor_option.geomgroup[_CULL_GROUP] = 0
        self._perturb = mujoco.MjvPerturb()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        extent = model.stat.extent
        self._near = model.vis.map.znear * extent
        self._far = model.vis.map.zfar * extent
        self.cull = True
        self._view_contexts: dict[tuple[int, int], Any] = {}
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
        mujoco.mjr_setBuffer(_OFFSCREEN, self._context)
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

        Each view gets its own scene update (``_update_view_scene``: geoms outside its frustum
        left out, the static world drawn after the moving bodies), is drawn into an offscreen
        buffer of exactly its size (``_view_context``) and read back from it. None of this
        changes an image (the depth test decides what is seen); all of it cuts llvmpipe's work.
        Each returned image is a fresh array (nothing returned is written again by a later
        call).

        Args:
            data: the simulation state.
            cameras: fixed camera ids.
            width: image width of every view [px].
            height: image height of every view [px].

        Returns:
            Per camera ``(rgb (H, W, 3) uint8, depth (H, W) float32 [m])``, top row first.
        """
        self._gl.make_current()
        ctx = self._view_context(width, height)
        mujoco.mjr_setBuffer(_OFFSCREEN, ctx)
        if self._rgbd_shape != (height, width):
            self._rgb_buf = np.empty((height, width, 3), dtype=np.uint8)
            self._z_buf = np.empty((height, width), dtype=np.float32)
            self._rgbd_shape = (height, width)
        rgb, z = self._rgb_buf, self._z_buf
        rect = mujoco.MjrRect(0, 0, width, height)
        out: list[tuple[np.ndarray, np.ndarray]] = []
        groups = self._model.geom_group.copy()
        try:
            for camera in cameras:
                self._update_view_scene(data, int(camera), width / height, groups)
                out.append(_draw_rgbd(self._scene, ctx, rect, rgb, z, self._near, self._far))
        finally:
            np.copyto(self._model.geom_group, groups)
        return out

    def update_view_scenes(
        self, data: Any, cameras: Sequence[int], width: int, height: int, scenes: Sequence[Any]
    ) -> None:
        """Fills one scene per head view from the current state, as ``render_rgbd`` would.

        This is the snapshot of a capture (no OpenGL): what is drawn later from ``scenes`` is
        the state now. ``CameraWorker`` draws them on a thread of its own.

        Args:
            data: the simulation state.
            cameras: fixed camera ids.
            width: image width of every view [px].
            height: image height of every view [px].
            scenes: one ``MjvScene`` per camera (``new_head_scene``), overwritten.
        """
        groups = self._model.geom_group.copy()
        try:
            for camera, scene in zip(cameras, scenes, strict=True):
                self._update_view_scene(data, int(camera), width / height, groups, scene)
        finally:
            np.copyto(self._model.geom_group, groups)

    def new_head_scene(self) -> Any:
        """A scene configured as the head views' (for ``update_view_scenes``)."""
        return _head_scene(self._model)

    @property
    def clip(self) -> tuple[float, float]:
        """The near and far clipping distances of every view ``(near, far)`` [m]."""
        return self._near, self._far

    def _update_view_scene(
        self, data: Any, camera: int, aspect: float, groups: np.ndarray, scene: Any = None
    ) -> None:
        """Fills the scene for one head view, in the order llvmpipe draws it fastest.

        Moving bodies (and decor) first, the static world (the textured floor, the walls) after:
        a floor fragment behind a robot or the table then fails the depth test before it is
        textured and shaded (measured: 0.5 ms less per capture of both views than the model's
        order; drawing the planes after the other static geoms bought nothing measurable). With
        ``cull``, geoms wholly outside the view's frustum are left out through a hidden geom
        group (llvmpipe would transform and light all their vertices only to clip them); the
        caller restores ``model.geom_group``.

        Args:
            data: the simulation state.
            camera: fixed camera id.
            aspect: image width / height [-].
            groups: the model's own geom groups.
            scene: the ``MjvScene`` to fill (default: the rig's own).
        """
        model, opt, pert, cam = self._model, self._sensor_option, self._perturb, self._camera
        scene = self._scene if scene is None else scene
        cam.fixedcamid = camera
        if self.cull:
            np.copyto(model.geom_group, groups)
            model.geom_group[self._outside_view(data, camera, aspect)] = _CULL_GROUP
        mujoco.mjv_updateScene(model, data, opt, pert, cam, _CAT_MOVING, scene)
        mujoco.mjv_addGeoms(model, data, opt, pert, _CAT_STATIC, scene)

    def _outside_view(self, data: Any, camera: int, aspect: float) -> np.ndarray:
        """Which geoms lie wholly outside a fixed camera's view frustum (conservative).

        A geom is outside when its bounding sphere (``geom_rbound`` about its centre, enlarged
        by ``CULL_MARGIN``) lies behind the near plane or beyond one of the four side planes.
        Planes (``rbound`` 0: unbounded) are never outside.

        Args:
            data: the simulation state (kinematics current).
            camera: fixed camera id.
            aspect: image width / height [-].

        Returns:
            (ngeom,) bool.
        """
        model = self._model
        rel = data.geom_xpos - data.cam_xpos[camera]
        local = rel @ data.cam_xmat[camera].reshape(3, 3)  # camera frame: x right, y up, -z ahead
        ahead = -local[:, 2]
        tan_y = math.tan(0.5 * math.radians(float(model.cam_fovy[camera])))
        tan_x = tan_y * aspect
        radius = model.geom_rbound + CULL_MARGIN
        # Signed distances to the side planes (outward normals, unit length).
        side_x = (np.abs(local[:, 0]) - tan_x * ahead) / math.sqrt(1.0 + tan_x * tan_x)
        side_y = (np.abs(local[:, 1]) - tan_y * ahead) / math.sqrt(1.0 + tan_y * tan_y)
        outside = (ahead < self._near - radius) | (side_x > radius) | (side_y > radius)
        outside &= model.geom_rbound > 0
        return outside

    def _view_context(self, width: int, height: int) -> Any:
        """The renderer context of the head-camera views: an offscreen buffer of one view's size.

        ``mjr_render`` clears its viewport with the scissor test on; llvmpipe clears a scissored
        part of a buffer by drawing a quad (per-pixel work, 0.2 ms per 320 x 240 view measured),
        a whole buffer with a fast clear. So the views get a buffer of exactly their size, next
        to the full-size one that ``render`` and ``segmentation`` use. Made once per size.

        Args:
            width: view width [px].
            height: view height [px].

        Returns:
            The ``mujoco.MjrContext``.
        """
        ctx = self._view_contexts.get((width, height))
        if ctx is None:
            ctx = _sized_context(self._model, width, height)
            self._view_contexts[(width, height)] = ctx
        return ctx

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
            mujoco.mjr_setBuffer(_OFFSCREEN, self._context)
            self._camera.fixedcamid = int(camera)
            mujoco.mjv_updateScene(
                self._model, data, self._sensor_option, self._perturb, self._camera,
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
            for ctx in self._view_contexts.values():
                ctx.free()
            self._view_contexts.clear()
            self._context.free()
            self._gl.free()
            self._gl = None


class _DrawThread:
    """One worker thread with its own EGL context and view-sized buffer (``CameraWorker``)."""

    def __init__(self, model: Any, width: int, height: int, name: str) -> None:
        self._model = model
        self._size = (width, height)
        self._gl: Any = None
        self._ctx: Any = None
        self.pool: ThreadPoolExecutor | None = ThreadPoolExecutor(1, thread_name_prefix=name)
        try:
            self.pool.submit(self._open).result()  # the GL context is current on that thread only
        except BaseException:
            self.close()
            raise

    def _open(self) -> None:
        width, height = self._size
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        self._ctx = _sized_context(self._model, width, height)
        mujoco.mjr_setBuffer(_OFFSCREEN, self._ctx)
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)
        self._z = np.empty((height, width), dtype=np.float32)
        self._rect = mujoco.MjrRect(0, 0, width, height)

    def draw(self, scenes: Sequence[Any], near: float, far: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """Runs on the thread: ``_draw_rgbd`` of each scene."""
        ctx, rect, rgb, z = self._ctx, self._rect, self._rgb, self._z
        return [_draw_rgbd(scene, ctx, rect, rgb, z, near, far) for scene in scenes]

    def _free(self) -> None:
        if self._ctx is not None:
            self._ctx.free()
            self._ctx = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def close(self) -> None:
        """Frees the GL context on its thread and joins the thread."""
        if self.pool is not None:
            self.pool.submit(self._free).result()
            self.pool.shutdown(wait=True)
            self.pool = None


class CameraWorker:
    """Draws head-view snapshots on threads of their own, while the caller goes on simulating.

    ``submit`` fills one scene per view from the current state on the caller's thread
    (``CameraRig.update_view_scenes``: what is drawn is exactly the state at that call); worker
    threads, each with its own EGL context and view-sized buffer, then rasterise, read back and
    convert them with the same calls as ``CameraRig.render_rgbd``, so the frames are
    bit-identical to a synchronous capture of that state. MuJoCo's Python bindings release the
    GIL inside ``mjr_render``, ``mjr_readPixels`` and ``mj_step``, and NumPy inside the depth
    conversion, so the drawing can overlap the caller's physics, and the views each other, on
    free cores.

    One capture is in flight at a time: ``submit`` first waits for the previous one.

    Args:
        rig: the rig whose scene update (culling, draw order) and clipping the views use.
        model: the scene's MuJoCo model.
        cameras: fixed camera ids of the views.
        width: image width of every view [px].
        height: image height of every view [px].
        threads: worker threads; view ``k`` is drawn by thread ``k % threads`` (1: one thread
            draws every view in turn; ``len(cameras)``: one thread per view).
    """

    def __init__(
        self, rig: CameraRig, model: Any, cameras: Sequence[int], width: int, height: int, threads: int = 1
    ) -> None:
        if not 1 <= threads <= len(cameras):
            raise ValueError(f"threads must be in [1, {len(cameras)}], got {threads}")
        self._rig = rig
        self._cameras = [int(c) for c in cameras]
        self._size = (width, height)
        self._scenes = [rig.new_head_scene() for _ in self._cameras]
        self._threads: list[_DrawThread] = []
        try:
            for k in range(threads):
                self._threads.append(_DrawThread(model, width, height, f"head-cameras-{k}"))
        except BaseException:
            self.close()
            raise
        self._pending: list[Future] = []

    @property
    def busy(self) -> bool:
        """Whether a submitted capture has not been collected yet."""
        return bool(self._pending)

    def submit(self, data: Any) -> None:
        """Takes the snapshot of every view now and starts drawing it on the worker threads.

        Args:
            data: the simulation state (kinematics current).
        """
        if not self._threads:
            raise RuntimeError("CameraWorker is closed")
        self.wait()
        width, height = self._size
        self._rig.update_view_scenes(data, self._cameras, width, height, self._scenes)
        near, far = self._rig.clip
        n = len(self._threads)
        self._pending = [
            t.pool.submit(t.draw, self._scenes[k::n], near, far) for k, t in enumerate(self._threads)
        ]

    def collect(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The frames of the last ``submit``, waiting for them if they are not drawn yet.

        Returns:
            Per camera ``(rgb (H, W, 3) uint8, depth (H, W) float32 [m])``, fresh arrays.

        Raises:
            RuntimeError: nothing was submitted; whatever the drawing raised is re-raised.
        """
        if not self._pending:
            raise RuntimeError("CameraWorker.collect without a submitted capture")
        pending, self._pending = self._pending, []
        parts = [f.result() for f in pending]
        n = len(parts)
        return [parts[k % n][k // n] for k in range(len(self._cameras))]

    def wait(self) -> None:
        """Waits for a capture in flight and discards it (before a reset, or to close)."""
        pending, self._pending = self._pending, []
        for f in pending:
            f.exception()  # waits; an error of a discarded capture does not matter

    def close(self) -> None:
        """Joins the worker threads and frees their GL contexts (each on its own thread)."""
        self.wait()
        for t in self._threads:
            t.close()
        self._threads = []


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


# ---------------------------------------------------------------------------- per-tick kernels
# The env's per-tick observation of both robots in one compiled call: at this size (two robots,
# 72 numbers each) Python and NumPy call overhead, not arithmetic, set the cost of a tick.

PROPRIO_WIDTH = 72
"""Length of one robot's proprioceptive vector (the env's ``PROPRIO_SLICES`` layout)."""
ODOMETRY_STATE = 7
"""Per robot: support foot (0 left, 1 right), the support foot's pose, the torso's pose."""


def leg_chains() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The torso-to-sole chains of the private kinematic model, for ``proprio_kernel``.

    Returns:
        ``(links (2, m, 14) [body pos 3, body quat 4, joint pos 3, joint axis 3, joint qpos0],
        joints (2, m) index into the 26 joints (``JOINT_NAMES``) or -1, lengths (2,),
        soles (2, 7) [site pos 3, site quat 4])``, left leg first.
    """
    model = _kinematic_model()
    chains = []
    for name in ("l_sole", "r_sole"):
        site = model.site(name).id
        body = int(model.site_bodyid[site])
        bodies = []
        while body != 1:  # up to the torso (the free body)
            if model.body_jntnum[body] > 1:
                raise ValueError(f"leg body {model.body(body).name} has more than one joint")
            bodies.append(body)
            body = int(model.body_parentid[body])
        chains.append((site, bodies[::-1]))
    m = max(len(b) for _, b in chains)
    links = np.zeros((2, m, 14))
    joints = np.full((2, m), -1, dtype=np.int64)
    lengths = np.zeros(2, dtype=np.int64)
    soles = np.zeros((2, 7))
    for leg, (site, bodies) in enumerate(chains):
        lengths[leg] = len(bodies)
        soles[leg, 0:3] = model.site_pos[site]
        soles[leg, 3:7] = model.site_quat[site]
        for k, b in enumerate(bodies):
            links[leg, k, 0:3] = model.body_pos[b]
            links[leg, k, 3:7] = model.body_quat[b]
            if model.body_jntnum[b] == 1:
                j = int(model.body_jntadr[b])
                if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                    raise ValueError(f"leg joint {model.joint(j).name} is not a hinge")
                links[leg, k, 7:10] = model.jnt_pos[j]
                links[leg, k, 10:13] = model.jnt_axis[j]
                adr = int(model.jnt_qposadr[j])
                links[leg, k, 13] = model.qpos0[adr]
                joints[leg, k] = adr - 7  # the free joint takes qpos[0:7]
    return links, joints, lengths, soles


@njit(cache=True)
def _mul_quat(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    out[0], out[1], out[2], out[3] = w, x, y, z


@njit(cache=True)
def _rot_vec_quat(v: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """``out = R(q) v`` (MuJoCo's ``mju_rotVecQuat``)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    # t = 2 (q_vec x v); out = v + w t + q_vec x t
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    out[0] = v[0] + w * tx + (y * tz - z * ty)
    out[1] = v[1] + w * ty + (z * tx - x * tz)
    out[2] = v[2] + w * tz + (x * ty - y * tx)


@njit(cache=True)
def _torso_in_sole(
    joints: np.ndarray, links: np.ndarray, jidx: np.ndarray, length: int, sole: np.ndarray, out: np.ndarray
) -> None:
    """Planar pose of the torso in one sole's frame (``LegKinematics.torso_in_soles``, compiled)."""
    pos = np.zeros(3)
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    tmp = np.empty(3)
    qtmp = np.empty(4)
    qloc = np.empty(4)
    for k in range(length):
        link = links[k]
        # body frame: parent pos + R(parent) body_pos, parent quat * body_quat
        _rot_vec_quat(link[0:3], quat, tmp)
        pos += tmp
        _mul_quat(quat, link[3:7], qtmp)
        quat[:] = qtmp
        j = jidx[k]
        if j >= 0:  # a hinge about its axis through its anchor
            _rot_vec_quat(link[7:10], quat, tmp)
            anchor = pos + tmp
            half = 0.5 * (joints[j] - link[13])
            s = math.sin(half)
            qloc[0] = math.cos(half)
            qloc[1] = link[10] * s
            qloc[2] = link[11] * s
            qloc[3] = link[12] * s
            _mul_quat(quat, qloc, qtmp)
            quat[:] = qtmp
            _rot_vec_quat(link[7:10], quat, tmp)
            pos = anchor - tmp
        quat /= math.sqrt(quat[0] ** 2 + quat[1] ** 2 + quat[2] ** 2 + quat[3] ** 2)
    _rot_vec_quat(sole[0:3], quat, tmp)
    pos += tmp
    _mul_quat(quat, sole[3:7], qtmp)
    w, x, y, z = qtmp[0], qtmp[1], qtmp[2], qtmp[3]
    yaw = math.atan2(2.0 * (x * y + w * z), w * w + x * x - y * y - z * z)
    c, s = math.cos(yaw), math.sin(yaw)  # the inverse of the sole's planar pose
    out[0] = -c * pos[0] - s * pos[1]
    out[1] = s * pos[0] - c * pos[1]
    out[2] = (-yaw + math.pi) % _TWO_PI - math.pi


@njit(cache=True)
def _compose_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    c, s = math.cos(a[2]), math.sin(a[2])
    x = a[0] + c * b[0] - s * b[1]
    y = a[1] + s * b[0] + c * b[1]
    yaw = (a[2] + b[2] + math.pi) % _TWO_PI - math.pi
    out[0], out[1], out[2] = x, y, yaw


@njit(cache=True)
def _inverse_into(a: np.ndarray, out: np.ndarray) -> None:
    c, s = math.cos(a[2]), math.sin(a[2])
    x = -c * a[0] - s * a[1]
    y = s * a[0] - c * a[1]
    yaw = (-a[2] + math.pi) % _TWO_PI - math.pi
    out[0], out[1], out[2] = x, y, yaw


@njit(cache=True)
def _clip(x: float, lo: float, hi: float) -> float:
    # np.minimum(np.maximum(x, lo), hi), NaN passing through as NumPy's does
    if x < lo:
        x = lo
    if x > hi:
        x = hi
    return x


@njit(cache=True)
def proprio_kernel(  # long: one compiled (numba) loop
    qpos: np.ndarray,
    qvel: np.ndarray,
    sensordata: np.ndarray,
    qpos_idx: np.ndarray,
    qvel_idx: np.ndarray,
    sensor_adr: np.ndarray,
    noise: np.ndarray,
    noise_cols: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    goal: np.ndarray,
    full_cols: np.ndarray,
    links: np.ndarray,
    link_joints: np.ndarray,
    link_lengths: np.ndarray,
    soles: np.ndarray,
    odometry: np.ndarray,
    switch_ratio: float,
    reset: bool,
) -> np.ndarray:
    """Every robot's proprioceptive observation (``PROPRIO_WIDTH`` numbers each), as float32.

    What ``LegOdometry``/``LegKinematics`` and the env's layout (``PROPRIO_SLICES``) define,
    compiled: encoders, gyro, accelerometer, IMU roll/pitch, FSRs, noise, the encoder angles
    clipped to the joint limits driving the leg odometry, the goal, everything clipped.

    Args:
        qpos: ``data.qpos``.
        qvel: ``data.qvel``.
        sensordata: ``data.sensordata``.
        qpos_idx: (robots, 25) qpos addresses of the actuated joints.
        qvel_idx: (robots, 25) dof addresses of the actuated joints.
        sensor_adr: (robots, 4) sensordata addresses of the gyro, the accelerometer, the torso
            quaternion and the first of the 8 contiguous FSRs.
        noise: (robots, k) noise added to the columns ``noise_cols`` (k may be 0).
        noise_cols: (k,) columns of the noise.
        low: (72,) lower bounds (the first 25: the joint limits the encoders read within).
        high: (72,) upper bounds.
        goal: (robots, 3) the goal in each odometry frame.
        full_cols: (26,) ``joints_to_full`` as a column index of the 25 encoder angles.
        links: ``leg_chains()[0]``.
        link_joints: ``leg_chains()[1]``.
        link_lengths: ``leg_chains()[2]``.
        soles: ``leg_chains()[3]``.
        odometry: (robots, ``ODOMETRY_STATE``) state, updated in place.
        switch_ratio: ``LegOdometry.switch_ratio``.
        reset: restart the odometry frame at the current torso pose (support: the left foot).

    Returns:
        (robots, ``PROPRIO_WIDTH``) float32, a fresh array.
    """
    n = qpos_idx.shape[0]
    out = np.empty((n, PROPRIO_WIDTH), dtype=np.float32)
    buf = np.empty(PROPRIO_WIDTH)
    full = np.empty(full_cols.shape[0])
    in_soles = np.empty((2, 3))
    tmp = np.empty(3)
    for i in range(n):
        for j in range(25):
            buf[j] = qpos[qpos_idx[i, j]]
            buf[25 + j] = qvel[qvel_idx[i, j]]
        g, a, q, f = sensor_adr[i, 0], sensor_adr[i, 1], sensor_adr[i, 2], sensor_adr[i, 3]
        for j in range(3):
            buf[50 + j] = sensordata[g + j]
            buf[53 + j] = sensordata[a + j]
        w, x, y, z = sensordata[q], sensordata[q + 1], sensordata[q + 2], sensordata[q + 3]
        buf[56] = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        buf[57] = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        for j in range(8):
            buf[58 + j] = sensordata[f + j]
        for j in range(noise.shape[1]):
            buf[noise_cols[j]] += noise[i, j]
        for j in range(25):
            buf[j] = _clip(buf[j], low[j], high[j])
        for j in range(full.shape[0]):
            full[j] = buf[full_cols[j]]
        for leg in range(2):
            _torso_in_sole(full, links[leg], link_joints[leg], link_lengths[leg], soles[leg], in_soles[leg])
        state = odometry[i]
        if reset:
            state[0] = 0.0
            state[4:7] = 0.0
            _inverse_into(in_soles[0], tmp)
            _compose_into(state[4:7], tmp, state[1:4])
        else:
            left = buf[58] + (buf[59] + buf[60] + buf[61])
            right = buf[62] + (buf[63] + buf[64] + buf[65])
            support = int(state[0])
            other = 1 - support
            loads = (left, right)
            if loads[other] > switch_ratio * loads[support] + 1e-6:
                # hand the odometry over to the new support foot at the current torso pose
                _inverse_into(in_soles[other], tmp)
                _compose_into(state[4:7], tmp, state[1:4])
                support = other
                state[0] = support
            _compose_into(state[1:4], in_soles[support], state[4:7])
        for j in range(3):
            buf[66 + j] = state[4 + j]
            buf[69 + j] = goal[i, j]
        for j in range(PROPRIO_WIDTH):
            out[i, j] = _clip(buf[j], low[j], high[j])
    return out
