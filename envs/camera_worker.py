"""Head-view snapshots drawn on worker threads while the caller goes on simulating.

``CameraWorker`` takes a snapshot of every head view on the caller's thread and rasterises it on
threads with EGL contexts of their own, with the same calls as ``CameraRig.render_rgbd``: the frames
are bit-identical to a synchronous capture of that state.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import mujoco
import numpy as np

from envs.camera_rig import CameraRig, draw_rgbd, sized_context

_OFFSCREEN = mujoco.mjtFramebuffer.mjFB_OFFSCREEN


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
        self._ctx = sized_context(self._model, width, height)
        mujoco.mjr_setBuffer(_OFFSCREEN, self._ctx)
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)
        self._z = np.empty((height, width), dtype=np.float32)
        self._rect = mujoco.MjrRect(0, 0, width, height)

    def draw(self, scenes: Sequence[Any], near: float, far: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """Runs on the thread: ``draw_rgbd`` of each scene."""
        ctx, rect, rgb, z = self._ctx, self._rect, self._rgb, self._z
        return [draw_rgbd(scene, ctx, rect, rgb, z, near, far) for scene in scenes]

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
