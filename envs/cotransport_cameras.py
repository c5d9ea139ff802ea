"""``cotransport_v1``'s head-camera frames (capture, latency, noise, blur) and its rendering.

``HeadCameraFrames`` (a mixin of ``envs.cotransport_v1.CotransportEnv``) captures both head views
at ``camera_rate_hz``, synchronously or on a worker (``camera_latency_ticks``), and applies the
episode's camera faults; it also renders the overview and any named camera, and the reference
segmentation of the visual feedback's calibration.
"""

from __future__ import annotations

import math
import os
import warnings
from typing import NamedTuple

import numpy as np

from envs.camera_rig import CameraRig
from envs.camera_worker import CameraWorker
from envs.depth_model import observed_depth
from envs.errors import ConfigError


class _Capture(NamedTuple):
    """A head-camera capture's own data, taken at its tick (``CotransportEnv._plan_capture``)."""

    due: int  # the tick (``num_cycles``) whose observation delivers it
    blackout: bool  # black frames (a camera blackout fault)
    depth_noise: tuple[np.ndarray, ...]  # per camera (H, W) float32, or empty: no depth noise
    image_noise: tuple[np.ndarray, ...]  # per camera (H, W, 3) float64 [grey levels], or empty
    blur: tuple[int, ...]  # per camera motion-blur length [px] (< 2: none)
    dropout: tuple[np.ndarray, ...]  # per camera (H, W) bool: drop the pixel if at an edge, or empty


def _blur(rgb: np.ndarray, length: int) -> np.ndarray:
    """Horizontal box blur of ``length`` pixels (motion blur of a yawing head)."""
    import cv2

    kernel = np.full((1, length), 1.0 / length, dtype=np.float32)
    return cv2.filter2D(rgb, -1, kernel)


class HeadCameraFrames:
    """The head cameras and rendering of ``CotransportEnv`` (a mixin: the state lives on the env)."""

    def _init_cameras(self) -> None:
        """No renderer, viewer, worker or capture in flight yet (they are made on first use)."""
        self._viewer = None
        self._rig: CameraRig | None = None
        self._worker: CameraWorker | None = None
        self._in_flight: _Capture | None = None

    def _update_frames(self) -> bool:
        """Delivers a capture that is due and captures when a frame is due; whether one arrived."""
        opts = self.options
        fresh = False
        pending = self._in_flight
        if pending is not None and self.num_cycles >= pending.due:
            self._in_flight = None
            self._frames = self._deliver(pending)
            fresh = True
        t = self.data.time
        if t + 1e-9 < self._next_frame_time:
            return fresh
        self._next_frame_time += self._camera_period
        if self._next_frame_time <= t:
            self._next_frame_time = t + self._camera_period
        if opts.head_camera_threads == 0:
            self._frames = self._capture_all()
            return True
        latency = opts.camera_latency_ticks
        capture = self._begin_capture(self.num_cycles + latency)
        if latency == 0 or self.num_cycles == 0:  # the frame at reset: no earlier state to show
            self._frames = self._deliver(capture)
            return True
        self._in_flight = capture
        return fresh

    def _capture_all(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """A frame of every head camera at this instant, drawn now (one scene update per view)."""
        opts = self.options
        capture = self._plan_capture(self.num_cycles)
        if capture.blackout:
            return self._finish_capture(capture, [])
        w, h = opts.camera_width, opts.camera_height
        return self._finish_capture(capture, self._camera_rig().render_rgbd(self.data, self._cameras, w, h))

    def _begin_capture(self, due: int) -> _Capture:
        """Snapshots every head view now and starts drawing it on the worker (``_finish_capture``)."""
        capture = self._plan_capture(due)
        if not capture.blackout:
            self._camera_worker().submit(self.data)
        return capture

    def _deliver(self, capture: _Capture) -> list[tuple[np.ndarray, np.ndarray]]:
        """The frames of a capture begun by ``_begin_capture`` (waiting for the worker if need be)."""
        return self._finish_capture(capture, [] if capture.blackout else self._camera_worker().collect())

    def _plan_capture(self, due: int) -> _Capture:
        """What a capture at this instant needs besides the drawing: blackout, noise, blur.

        Everything that reads the state or the generator is taken here, at the capture tick and
        in the order of the synchronous capture, so that a delayed frame equals the synchronous
        one bit for bit and the generator's stream does not depend on the latency.
        """
        opts = self.options
        faults = self._faults
        t = self.data.time
        if any(t0 <= t < t1 for t0, t1 in faults.camera_blackouts):
            return _Capture(due, True, (), (), (), ())
        shape = (opts.camera_height, opts.camera_width)
        depth_noise, image_noise, blur, dropout = [], [], [], []
        for i in range(len(self.possible_agents)):
            if faults.depth_noise_std > 0:
                depth_noise.append(self._rng.normal(0.0, faults.depth_noise_std, shape).astype(np.float32))
            blur.append(self._blur_length(i) if faults.motion_blur else 0)
            if faults.image_noise_std > 0:
                image_noise.append(self._rng.normal(0.0, faults.image_noise_std, (*shape, 3)))
            if faults.depth_edge_dropout > 0:
                dropout.append(self._rng.random(shape) < faults.depth_edge_dropout)
        return _Capture(due, False, tuple(depth_noise), tuple(image_noise), tuple(blur), tuple(dropout))

    def _finish_capture(
        self, capture: _Capture, frames: list[tuple[np.ndarray, np.ndarray]]
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """The observed frames: the drawn ones with the capture's depth range, noise and blur."""
        opts = self.options
        h, w = opts.camera_height, opts.camera_width
        if capture.blackout:
            return [
                (np.zeros((h, w, 3), np.uint8), np.zeros((h, w), np.float32)) for _ in self.possible_agents
            ]
        out = []
        for i, (rgb, depth) in enumerate(frames):
            depth = observed_depth(
                depth,
                opts.depth_range,
                capture.depth_noise[i] if capture.depth_noise else None,
                capture.dropout[i] if capture.dropout else None,
                self._faults.depth_edge_jump,
            )
            if capture.blur[i] >= 2:
                rgb = _blur(rgb, capture.blur[i])
            if capture.image_noise:
                rgb = np.clip(rgb.astype(np.float32) + capture.image_noise[i], 0, 255).astype(np.uint8)
            out.append((rgb, depth))
        return out

    def _drop_capture(self) -> None:
        """Discards a capture in flight (waiting for the worker to finish drawing it)."""
        self._in_flight = None
        if self._worker is not None:
            self._worker.wait()

    def _blur_length(self, i: int) -> int:
        """Length of robot ``i``'s horizontal motion blur now [px] (head yaw rate x exposure)."""
        yaw_rate = abs(self.data.sensordata[self._gyro[i] + 2]) + abs(self.data.qvel[self._head_yaw_dof[i]])
        focal = 0.5 * self.options.camera_height / math.tan(math.radians(22.5))
        return int(round(yaw_rate * self._faults.exposure * focal))

    def _camera_worker(self) -> CameraWorker:
        if self._worker is None:
            opts = self.options
            self._worker = CameraWorker(
                self._camera_rig(), self.model, self._cameras, opts.camera_width, opts.camera_height,
                threads=opts.head_camera_threads,
            )  # fmt: skip
        return self._worker

    def _camera_rig(self) -> CameraRig:
        if self._rig is None:
            os.environ.setdefault("MUJOCO_GL", "egl")
            opts = self.options
            self._rig = CameraRig(
                self.model,
                max(opts.render_width, opts.camera_width),
                max(opts.render_height, opts.camera_height),
            )
        return self._rig

    def render(self) -> np.ndarray | None:
        """Renders the overview camera (``rgb_array``) or updates the viewer (``human``).

        Returns:
            An (H, W, 3) uint8 image in ``rgb_array`` mode, else ``None``. Without a display,
            ``human`` mode renders nothing (it warns once).
        """
        if self.render_mode is None:
            warnings.warn("render() called with render_mode=None", stacklevel=2)
            return None
        if self.render_mode == "rgb_array":
            return self.render_camera("overview")
        if self._viewer is None:
            if not os.environ.get("DISPLAY"):
                if not getattr(self, "_warned_display", False):
                    warnings.warn("render_mode='human' needs a display; nothing is shown", stacklevel=2)
                    self._warned_display = True
                return None
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
        self._viewer.sync()
        return None

    def render_camera(self, camera: str, width: int | None = None, height: int | None = None) -> np.ndarray:
        """Renders any named camera (``overview``, ``r1/head_camera``, ``r2/head_camera``).

        Args:
            camera: camera name.
            width: image width [px] (default ``render_width``).
            height: image height [px] (default ``render_height``).

        Returns:
            An (H, W, 3) uint8 image.
        """
        names = [self.model.camera(c).name for c in range(self.model.ncam)]
        if camera not in names:
            raise ConfigError(f"unknown camera {camera!r}; cameras: {names}")
        w = width or self.options.render_width
        h = height or self.options.render_height
        return self._camera_rig().render(self.data, self.model.camera(camera).id, w, h, depth=False).rgb

    def reference_segmentation(self, agent: str) -> np.ndarray:
        """Calibration image: which head-camera pixels of ``agent`` show the *other* robot.

        The paper built the visual-feedback reference mask once, at initialisation, against a
        known background (Sec. 6.2); this is that calibration step, taken from MuJoCo's
        segmentation rendering. Call it right after ``reset()``.

        Args:
            agent: the observing agent.

        Returns:
            (H, W) bool mask at the head camera's resolution.
        """
        i = self.possible_agents.index(self._check_agent(agent))
        if len(self.possible_agents) < 2:
            raise ConfigError("reference_segmentation needs the pair (robots=2)")
        seg = self._camera_rig().segmentation(
            self.data, self._cameras[i], self.options.camera_width, self.options.camera_height
        )
        return np.isin(seg, self.scene.robot_geoms[1 - i])

    def close(self) -> None:
        """Joins the head cameras' worker thread, frees the renderers and the viewer."""
        self._in_flight = None
        if self._worker is not None:
            self._worker.close()
            self._worker = None
        if self._rig is not None:
            self._rig.close()
            self._rig = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
