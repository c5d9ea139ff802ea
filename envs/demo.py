"""Demo: the standing pair holds the table for 10 s; writes an MP4 and a PNG.

python -m envs.demo --out runs/demo [--seconds 10]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v2 as imageio  # noqa: E402
import mujoco  # noqa: E402

from envs.scene import SceneOptions, build_scene  # noqa: E402
from envs.scene_welds import weld_residuals  # noqa: E402


def main() -> None:
    """Runs the demo."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("runs/demo"))
    p.add_argument("--seconds", type=float, default=10.0)
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    scene = build_scene(SceneOptions())
    model, data = scene.model, mujoco.MjData(scene.model)
    scene.reset(data)
    renderer = mujoco.Renderer(model, 480, 640)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = (*scene.options.start[:2], 0.3)
    camera.distance, camera.azimuth, camera.elevation = 1.8, 120.0, -20.0
    fps = 30
    per_frame = int(round(1.0 / (fps * model.opt.timestep)))
    worst = 0.0
    with imageio.get_writer(args.out / "standing.mp4", fps=fps, macro_block_size=1) as video:
        for step in range(int(args.seconds / model.opt.timestep)):
            mujoco.mj_step(model, data)
            worst = max(worst, weld_residuals(scene, data).max())
            if step % per_frame == 0:
                renderer.update_scene(data, camera=camera)
                video.append_data(renderer.render())
    renderer.update_scene(data, camera=camera)
    imageio.imwrite(args.out / "standing.png", renderer.render())
    renderer.update_scene(data, camera="r1/head_camera")
    imageio.imwrite(args.out / "r1_head_camera.png", renderer.render())
    renderer.close()
    print(f"wrote {args.out}/standing.mp4, standing.png, r1_head_camera.png")
    print(f"simulated {args.seconds:.1f} s; largest hand-weld residual {1000 * worst:.2f} mm")


if __name__ == "__main__":
    main()
