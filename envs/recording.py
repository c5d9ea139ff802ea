"""Recording an episode of ``cotransport_v1`` to MP4."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import imageio.v2 as imageio


@dataclass(frozen=True)
class Recording:
    """What ``record_episode`` wrote.

    Attributes:
        path: the MP4 file.
        frames: frames written.
        steps: env steps run.
        termination: the episode's end cause ("" when it ran out of steps).
    """

    path: Path
    frames: int
    steps: int
    termination: str


def record_episode(
    env: Any,
    policy: Callable[[dict[str, Any]], dict[str, Any]],
    path: str | Path,
    max_steps: int = 1000,
    fps: int = 30,
    camera: str = "overview",
    seed: int | None = None,
) -> Recording:
    """Runs one episode and writes the chosen camera to an MP4 at ``fps``.

    Args:
        env: a ``cotransport_v1`` parallel env.
        policy: maps ``{agent: observation}`` to ``{agent: action}``.
        path: output MP4 path (folders are created).
        max_steps: most env steps to run.
        fps: video frame rate [Hz] (frames are taken every ``1 / fps`` s of simulated time).
        camera: camera to record (``overview``, ``r1/head_camera``, ...).
        seed: reset seed.

    Returns:
        What was written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    obs, _ = env.reset(seed=seed)
    dt = env.options.control_dt
    every = max(1, round(1.0 / (fps * dt)))
    frames, steps, cause = 0, 0, ""
    with imageio.get_writer(path, fps=fps, macro_block_size=1) as video:
        video.append_data(env.render_camera(camera))
        frames += 1
        while env.agents and steps < max_steps:
            obs, _, _, _, infos = env.step(policy(obs))
            steps += 1
            if infos:
                cause = next(iter(infos.values()))["termination"]
            if steps % every == 0 or not env.agents:
                video.append_data(env.render_camera(camera))
                frames += 1
    return Recording(path=path, frames=frames, steps=steps, termination=cause)
