"""The head cameras' offscreen renderer: RGB and metric depth of several views in one pass.

``CameraRig`` draws the head views (and the overview) in one EGL context; for the head views it
culls geoms outside each view's frustum and draws the static world after the moving bodies, which
changes no pixel but cuts llvmpipe's work. ``envs.camera_worker`` draws the same views on threads
of their own with ``draw_rgbd`` and ``sized_context``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

_CAT_ALL = mujoco.mjtCatBit.mjCAT_ALL
_CAT_STATIC = mujoco.mjtCatBit.mjCAT_STATIC
_CAT_MOVING = int(_CAT_ALL) & ~int(_CAT_STATIC)  # dynamic bodies and decor
_OFFSCREEN = mujoco.mjtFramebuffer.mjFB_OFFSCREEN
_CULL_GROUP = 5  # a geom group the head-camera views never show
CULL_MARGIN = 0.01
"""Margin added to a geom's bounding radius before it is culled from a head view [m]."""
_RND = mujoco.mjtRndFlag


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


def sized_context(model: Any, width: int, height: int) -> Any:
    """An ``MjrContext`` (in the current GL context) whose offscreen buffer is ``width x height`` [px]."""
    visual = model.vis.global_
    size = (visual.offwidth, visual.offheight)
    visual.offwidth, visual.offheight = width, height
    try:
        return mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
    finally:
        visual.offwidth, visual.offheight = size


def draw_rgbd(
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
                out.append(draw_rgbd(self._scene, ctx, rect, rgb, z, self._near, self._far))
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
            ctx = sized_context(self._model, width, height)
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
