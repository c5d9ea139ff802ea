"""The demo video's MuJoCo views: a camera following the pair and an orthographic top-down map.

Both views draw a copy of the env's model whose obstacles are a solid orange, its walls dark grey
and its floor a plain light grey (:func:`display_model`): the textures stay in the env's own model,
which the head cameras draw, so the vision sees what it always saw. The views read the simulation
state (display only) and change nothing in it.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import mujoco
import numpy as np

from envs.video import FrameLayout, TopDownView

OBSTACLE_RGBA = (0.8, 0.33, 0.05, 1.0)
"""The obstacles' colour in the demo's views (the floor's is ``FLOOR_RGBA``)."""
WALL_RGBA = (0.3, 0.32, 0.36, 0.2)
"""The walls' colour, see-through: the follow camera looks over them from outside the room."""
FLOOR_RGBA = (0.86, 0.86, 0.84, 1.0)
FOLLOW_DISTANCE = 2.5
"""The follow camera's distance from the table [m]: both robots and the table in view."""
FOLLOW_ELEVATION = -38.0
"""The follow camera's elevation [deg] (negative: looking down)."""
FOLLOW_SMOOTHING_S = 1.5
"""Time constant of the follow camera's smoothing [s]: it turns and moves with the pair, not its sway."""


def _geom_names(model: Any) -> list[str]:
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(model.ngeom)]


def display_model(model: Any, size: tuple[int, int]) -> Any:
    """A copy of the scene's model for the demo's views: plain colours, an offscreen buffer of ``size``.

    Args:
        model: the env's compiled model (not changed).
        size: the largest view ``(width, height)`` [px].

    Returns:
        The copy: obstacles ``OBSTACLE_RGBA``, walls ``WALL_RGBA``, floor ``FLOOR_RGBA``, untextured.
    """
    shown = copy.copy(model)
    shown.vis.global_.offwidth = max(int(shown.vis.global_.offwidth), size[0])
    shown.vis.global_.offheight = max(int(shown.vis.global_.offheight), size[1])
    shown.vis.headlight.ambient[:] = 0.1  # the scene's lights alone: colours not washed out from above
    shown.vis.headlight.diffuse[:] = 0.3
    shown.vis.headlight.specular[:] = 0.0
    shown.light_specular[:] = 0.0  # no highlight whitening the tops of the boxes seen from above
    for g, name in enumerate(_geom_names(shown)):
        base = name.removeprefix("visual_")
        rgba = (
            OBSTACLE_RGBA if base.startswith("obstacle") else WALL_RGBA if base.startswith("wall")
            else FLOOR_RGBA if base == "floor" else None
        )  # fmt: skip
        if rgba is not None:
            shown.geom_matid[g] = -1
            shown.geom_rgba[g] = rgba
    return shown


def _unwrap_towards(angle: float, reference: float) -> float:
    """``angle`` plus the multiple of 360 that brings it nearest ``reference`` [deg]."""
    return angle + 360.0 * round((reference - angle) / 360.0)


class DemoViews:
    """Renders the follow camera and the top-down view of the demo frame.

    Args:
        model: the env's model (copied, see :func:`display_model`).
        room: the map's room ``(x_min, y_min, x_max, y_max)`` [m].
        layout: the frame's layout (the views' sizes).
    """

    def __init__(self, model: Any, room: tuple[float, float, float, float], layout: FrameLayout) -> None:
        f, t = layout.follow, layout.top_down
        self.model = display_model(model, (max(f.w, t.w), max(f.h, t.h)))
        self.view = TopDownView(tuple(float(v) for v in room), t.w)
        self._follow = mujoco.Renderer(self.model, f.h, f.w)
        self._top = mujoco.Renderer(self.model, t.h, t.w)
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0  # no decor markers
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.distance, self._camera.elevation = FOLLOW_DISTANCE, FOLLOW_ELEVATION
        self._top_camera = self._top_down_camera()
        self._state: tuple[np.ndarray, float] | None = None  # smoothed look-at [m] and azimuth [deg]
        self._time = 0.0

    def _top_down_camera(self) -> Any:
        """An orthographic camera straight down over the view's centre, north (+y) up."""
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.orthographic = 1
        cx, cy = self.view.centre
        cam.lookat[:] = (cx, cy, 0.0)
        cam.distance, cam.azimuth, cam.elevation = 10.0, 90.0, -90.0
        return cam

    def follow(self, data: Any, table_pose: np.ndarray) -> np.ndarray:
        """The follow camera: beside the pair, looking across the table at both robots.

        Args:
            data: the simulation state.
            table_pose: the table's world pose ``(x, y, yaw)`` [m, m, rad] (ground truth, display).

        Returns:
            ``(h, w, 3)`` uint8 RGB.
        """
        x, y, yaw = (float(v) for v in table_pose)
        target = np.array([x, y, 0.25])
        azimuth = math.degrees(yaw) + 90.0  # across the pair's line: both robots side by side
        if self._state is None:
            self._state = (target, azimuth)
        else:
            look, az = self._state
            dt = max(float(data.time) - self._time, 0.0)
            k = 1.0 - math.exp(-dt / FOLLOW_SMOOTHING_S)
            az_target = _unwrap_towards(azimuth, az)
            if abs(_unwrap_towards(azimuth + 180.0, az) - az) < abs(az_target - az):
                az_target = _unwrap_towards(azimuth + 180.0, az)  # the nearer side of the pair
            self._state = (look + k * (target - look), az + k * (az_target - az))
        self._time = float(data.time)
        self._camera.lookat[:], self._camera.azimuth = self._state
        self._follow.update_scene(data, self._camera, self._option)
        return self._follow.render()

    def top_down(self, data: Any) -> np.ndarray:
        """The orthographic top-down view of the room (``self.view`` maps its pixels).

        Returns:
            ``(side, side, 3)`` uint8 RGB.
        """
        self._top.update_scene(data, self._top_camera, self._option)
        half = self.view.half_extent
        for cam in self._top.scene.camera:  # the frustum exactly the view's square of the world
            cam.orthographic = 1
            cam.frustum_center = 0.0
            cam.frustum_width = half
            cam.frustum_bottom, cam.frustum_top = -half, half
        return self._top.render()

    def close(self) -> None:
        """Frees the renderers."""
        self._follow.close()
        self._top.close()
