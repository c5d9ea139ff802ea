"""The demo video of a pipeline episode: what the pair planned and mapped, drawn over the views.

Each frame (``envs.video``) has a camera following the pair, the two head cameras' images (the
observations themselves), and a top-down view of the room over which the policy's own state is
drawn: the table path it plans to walk, the pair's footprints where it believes the robots are,
its goal, and the occupancy grid it has mapped. That state is read, copied and drawn, never written:
the video changes nothing the policy does. Placing the policy's map frame in the world takes the
env's ground truth (the goal's true pose), as the metrics do; it is display only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from envs.se2 import compose
from envs.video import MappedGrid, Overlay, VideoOptions, draw_overlay, frame_layout
from envs.video import compose as compose_frame


def _corners(fp: Any) -> np.ndarray:
    """The ``(4, 2)`` corners of a ``Footprint`` (centre, yaw, length, width) [m]."""
    c, s = np.cos(fp.yaw), np.sin(fp.yaw)
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * 0.5 * np.array([fp.length, fp.width])
    return np.array([fp.x, fp.y]) + half @ np.array([[c, s], [-s, c]])


def _to_world(frame: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map-frame points ``(N, 2)`` into the world, the map frame at world pose ``frame`` [m]."""
    c, s = np.cos(frame[2]), np.sin(frame[2])
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return frame[:2] + pts @ np.array([[c, s], [-s, c]])


def policy_overlay(policy: Any, frame: np.ndarray) -> Overlay:
    """What the policy planned and mapped, in the world, for the top-down panel (read only).

    Args:
        policy: the ``ScriptedPolicy`` (after ``reset``).
        frame: the world pose ``(x, y, yaw)`` of the policy's map frame [m, m, rad].

    Returns:
        The plan's table path, the believed pair's footprints (robots and table), the pair at the
        goal, and the mapped grid.
    """
    from baseline.perception.mapping import pair_footprints
    from envs.maps.spec import Pose2D, pair_footprint

    plan = np.zeros((0, 2))
    if policy.plan is not None:
        plan = _to_world(frame, np.asarray(policy.plan.table, dtype=float)[:, :2])
    believed = pair_footprints(*policy.pair_estimate(), margin=0.0)
    goal = compose(frame, np.asarray(policy.goal, dtype=float))
    grid = policy.mapper.grid()
    return Overlay(
        plan=plan,
        footprints=tuple(_to_world(frame, _corners(fp)) for fp in believed),
        goal=tuple(pair_footprint(Pose2D(*(float(v) for v in goal)))),
        grid=MappedGrid(grid.occupied, grid.known, grid.resolution, tuple(grid.origin), tuple(frame)),
    )


class EpisodeVideo:
    """Writes an episode's demo video (MP4) and one still (PNG) as the episode runs.

    Args:
        path: the MP4 file (folders are created); the still goes beside it, suffix ``.png``.
        env: the ``cotransport_v1`` env (its model is copied for the views, not changed).
        options: frame rate, size, playback speed and the still's time.
        title: the map's name, written in each frame's caption.
    """

    def __init__(self, path: Path, env: Any, options: VideoOptions, title: str) -> None:
        import imageio.v2 as imageio

        from envs.video_render import DemoViews

        self.path, self.options, self.title = Path(path), options, title
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.layout = frame_layout(options.size)
        self.views = DemoViews(env.model, env.map.room, self.layout)
        self._cells = self.views.view.pixel_centres()
        self._index: tuple[tuple, np.ndarray] | None = None  # a grid geometry and its pixels' cells
        self._every = max(1, round(1.0 / (options.fps * env.options.control_dt)))
        self._writer = imageio.get_writer(self.path, fps=options.fps * options.speed, macro_block_size=1)
        self.frames = 0
        self.still: Path | None = None

    def due(self, tick: int) -> bool:
        """Whether control tick ``tick`` gets a frame (every ``1 / fps`` simulated seconds)."""
        return tick % self._every == 0

    def frame(
        self, data: Any, obs: dict[str, Any], info: dict[str, Any], policy: Any, frame: np.ndarray
    ) -> np.ndarray:
        """One frame of the video now.

        Args:
            data: the simulation state.
            obs: the agents' last observations (their head images are the insets).
            info: robot 1's last info (the table's true pose places the follow camera; the time
                and the distance to the goal go in the caption).
            policy: the ``ScriptedPolicy`` (read only: its plan, estimate, goal, grid and phase).
            frame: the world pose of the policy's map frame [m, m, rad].

        Returns:
            ``(height, width, 3)`` uint8 RGB.
        """
        follow = self.views.follow(data, np.asarray(info["table_pose"], dtype=float))
        top = self.views.top_down(data).copy()
        overlay = policy_overlay(policy, frame)
        draw_overlay(top, self.views.view, overlay, self._grid_index(overlay))
        blank = np.zeros((1, 1, 3), np.uint8)
        heads = tuple(np.asarray(obs[a]["rgb"]) if "rgb" in obs.get(a, {}) else blank for a in ("r1", "r2"))
        caption = (
            f"{self.title}   t {float(info['time']):5.1f} s   {policy.status.phase}   "
            f"plans {policy.status.plans}   {float(info['distance_to_goal']):.2f} m to goal"
        )
        return compose_frame(self.layout, follow, top, heads, caption)  # type: ignore[arg-type]

    def _grid_index(self, overlay: Overlay) -> np.ndarray | None:
        """The top-down pixels' grid cells, computed again only when the grid's geometry changes."""
        grid = overlay.grid
        if grid is None:
            return None
        if self._index is None or self._index[0] != grid.geometry:
            self._index = (grid.geometry, grid.cell_index(*self._cells))
        return self._index[1]

    def record(
        self, data: Any, obs: dict[str, Any], info: dict[str, Any], policy: Any, frame: np.ndarray
    ) -> None:
        """Appends a frame (:meth:`frame`), and saves it as the still at ``options.still_s``."""
        image = self.frame(data, obs, info, policy, frame)
        self._writer.append_data(image)
        self.frames += 1
        still = self.options.still_s
        if self.still is None and still is not None and float(info["time"]) >= still:
            import imageio.v2 as imageio

            self.still = self.path.with_suffix(".png")
            imageio.imwrite(self.still, image)

    def close(self) -> None:
        """Finishes the MP4 and frees the renderers."""
        self._writer.close()
        self.views.close()


def add_video_arguments(p: Any) -> None:
    """Adds ``--video-fps``, ``--video-size``, ``--video-speed`` and ``--video-still`` to a parser."""
    d = VideoOptions()
    p.add_argument("--video-fps", type=float, default=d.fps,
                   help=f"video frames per simulated second (default {d.fps:g}; fewer: cheaper)")  # fmt: skip
    p.add_argument("--video-size", default=f"{d.size[0]}x{d.size[1]}", help="video frame WIDTHxHEIGHT [px]")
    p.add_argument("--video-speed", type=float, default=d.speed,
                   help=f"playback speed over real time (default {d.speed:g})")  # fmt: skip
    still = f"simulated time of the still PNG beside the MP4 (default {d.still_s:g})"
    p.add_argument("--video-still", type=float, default=d.still_s, metavar="SECONDS", help=still)


def video_options(p: Any, args: Any) -> VideoOptions:
    """The ``VideoOptions`` of parsed ``add_video_arguments`` flags (``p.error`` on a bad value)."""
    from envs.errors import ConfigError
    from envs.video import parse_size

    try:
        return VideoOptions(args.video_fps, parse_size(args.video_size), args.video_speed, args.video_still)
    except ConfigError as exc:
        p.error(str(exc))
        raise  # p.error exits; this satisfies the type checker
