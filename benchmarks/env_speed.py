"""Env speed: ``cotransport_v0`` steps per second with cameras off and on, against raw physics.

    python -m benchmarks.env_speed [--json PATH] [--steps 1000] [--map paper_1]

Raw physics = ``mj_step`` x ``substeps`` on the same compiled model, in the same run, with the same
servo targets (the standing pair). Overhead = env time per step / raw time per step - 1. The
head-camera capture (both robots' RGB-D frames at one instant) is broken down into its parts:
scene update, rasterisation (OpenGL, llvmpipe without a GPU), read-back, depth conversion.
"""

from __future__ import annotations

import os
import time
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks.common import parser, print_table, write_json  # noqa: E402
from envs import cotransport_v0  # noqa: E402
from envs.robot import nominal_posture  # noqa: E402


def time_env(env, steps: int) -> tuple[float, float]:
    """Seconds per env step (wall clock, process CPU time), holding the nominal posture."""
    action = np.delete(nominal_posture(), 8)
    obs, _ = env.reset(seed=0)
    actions = {a: action for a in env.agents}
    for _ in range(20):  # warm-up (renderer creation)
        env.step(actions)
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        env.step(actions)
    return (time.perf_counter() - start) / steps, (time.process_time() - cpu) / steps


def time_raw(env, steps: int) -> tuple[float, float]:
    """Seconds per ``substeps`` raw ``mj_step`` calls on the env's own model (wall, CPU)."""
    model, data = env.model, mujoco.MjData(env.model)
    env.scene.reset(data)
    substeps = env.options.substeps
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        for _ in range(substeps):
            mujoco.mj_step(model, data)
    return (time.perf_counter() - start) / steps, (time.process_time() - cpu) / steps


def time_capture(env, repeats: int = 30) -> dict[str, Any]:
    """Seconds per capture of every head camera, and of its parts (best of 3 x ``repeats``).

    Each entry (but ``cameras``) is ``(wall clock, process CPU time)``.

    The parts repeat what ``CameraRig.render_rgbd`` does: per view a scene update (geoms
    outside the view culled, moving bodies before the static world), a rasterisation into the
    view-sized buffer, its read-back and the depth conversion with the flipped copies.
    """
    rig = env._camera_rig()
    data = env.data
    w, h = env.options.camera_width, env.options.camera_height
    cams = env._cameras
    k = len(cams)
    ctx = rig._view_context(w, h)
    rgb = np.empty((h, w, 3), np.uint8)
    z = np.empty((h, w), np.float32)
    one = np.empty((1, 1, 3), np.uint8)
    full = mujoco.MjrRect(0, 0, w, h)
    groups = env.model.geom_group.copy()

    def update():  # every view's scene update, culling included
        for c in cams:
            rig._update_view_scene(data, int(c), w / h, groups)
        np.copyto(env.model.geom_group, groups)

    def rasterise():  # every view updated and drawn, finished (a 1-pixel read waits for it)
        rig._gl.make_current()
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
        for c in cams:
            rig._update_view_scene(data, int(c), w / h, groups)
            mujoco.mjr_render(full, rig._scene, ctx)
            mujoco.mjr_readPixels(one, None, mujoco.MjrRect(0, 0, 1, 1), ctx)
        np.copyto(env.model.geom_group, groups)

    def read():
        for _ in range(k):
            mujoco.mjr_readPixels(rgb, z, full, ctx)

    def convert():
        near, far = rig._near, rig._far
        for _ in range(k):
            d = z[::-1].copy()
            np.multiply(d, 1.0 - near / far, out=d)
            np.subtract(1.0, d, out=d)
            np.divide(near, d, out=d)
            rgb[::-1].copy()

    def capture():
        env._capture_all()

    def best(f):
        f()
        wall, cpu = [], []
        for _ in range(3):
            start, start_cpu = time.perf_counter(), time.process_time()
            for _ in range(repeats):
                f()
            wall.append((time.perf_counter() - start) / repeats)
            cpu.append((time.process_time() - start_cpu) / repeats)
        return min(wall), min(cpu)

    update()
    rasterise()
    return {
        "capture": best(capture),
        "scene_updates": best(update),
        "rasterise": best(rasterise),
        "read_back": best(read),
        "depth_and_copies": best(convert),
        "cameras": k,
    }


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--map", default="paper_1")
    p.add_argument("--repeats", type=int, default=3, help="interleaved repeats; the best counts")
    args = p.parse_args()
    off = cotransport_v0.parallel_env(map=args.map, cameras=False, max_cycles=10**6)
    on = cotransport_v0.parallel_env(map=args.map, cameras=True, max_cycles=10**6)
    # Interleave the measurements so that machine noise hits all of them alike.
    raw, t_off, t_on = [], [], []
    for _ in range(args.repeats):
        raw.append(time_raw(off, args.steps))
        t_off.append(time_env(off, args.steps))
        t_on.append(time_env(on, args.steps))
    # Best of the repeats, wall clock and CPU time (the process's, llvmpipe's threads included):
    # on a shared machine the CPU time is the steadier figure.
    (raw_s, raw_c), (off_s, off_c), (on_s, on_c) = (
        (min(w for w, _ in t), min(c for _, c in t)) for t in (raw, t_off, t_on)
    )
    dt = off.options.control_dt
    rows = [
        ["raw mj_step x substeps", 1 / raw_s, dt / raw_s, 0.0, raw_s * 1e6, raw_c * 1e6, 0.0],
        [
            "env, cameras off",
            1 / off_s,
            dt / off_s,
            off_s / raw_s - 1,
            off_s * 1e6,
            off_c * 1e6,
            off_c / raw_c - 1,
        ],
        [
            f"env, cameras on ({on.options.camera_rate_hz:g} Hz)",
            1 / on_s,
            dt / on_s,
            on_s / raw_s - 1,
            on_s * 1e6,
            on_c * 1e6,
            on_c / raw_c - 1,
        ],
    ]
    print_table(
        f"cotransport_v0 speed on {args.map} (best of {args.repeats} x {args.steps} steps, one core)",
        ["case", "steps/s", "real-time factor", "overhead vs raw", "us/step", "CPU us/step", "CPU overhead"],
        rows,
    )
    print(
        f"\ncameras on / cameras off: {on_s / off_s:.2f}x the time per step "
        f"({on_c / off_c:.2f}x the CPU time)"
    )
    cap = time_capture(on)
    per_step = on.options.camera_rate_hz * on.options.control_dt
    print_table(
        f"head-camera capture ({cap['cameras']} RGB-D frames of {on.options.camera_width} x "
        f"{on.options.camera_height} at one instant, every {1 / per_step:.3g} steps)",
        ["part", "ms per capture", "CPU ms per capture", "CPU us per step (amortised)"],
        [
            [name.replace("_", " "), cap[name][0] * 1e3, cap[name][1] * 1e3, cap[name][1] * per_step * 1e6]
            for name in ("capture", "scene_updates", "rasterise", "read_back", "depth_and_copies")
        ],
    )
    budget = off_c / per_step
    in_step = (on_c - off_c) / per_step
    print(
        f"\ngoal cameras on <= 2x off: a capture may cost {budget * 1e3:.2f} ms CPU "
        f"(= cameras-off CPU step time x {1 / per_step:.3g} steps); it costs "
        f"{cap['capture'][1] * 1e3:.2f} ms alone, {in_step * 1e3:.2f} ms inside the stepping "
        f"(the on - off CPU step time x {1 / per_step:.3g})"
    )
    write_json(
        args.json,
        {
            "map": args.map,
            "steps": args.steps,
            "raw_us_per_step": raw_s * 1e6,
            "env_cameras_off_us_per_step": off_s * 1e6,
            "env_cameras_on_us_per_step": on_s * 1e6,
            "overhead_cameras_off": off_s / raw_s - 1,
            "cameras_on_over_off": on_s / off_s,
            "raw_cpu_us_per_step": raw_c * 1e6,
            "env_cameras_off_cpu_us_per_step": off_c * 1e6,
            "env_cameras_on_cpu_us_per_step": on_c * 1e6,
            "cpu_overhead_cameras_off": off_c / raw_c - 1,
            "cpu_cameras_on_over_off": on_c / off_c,
            "real_time_factor_cameras_off": dt / off_s,
            "real_time_factor_cameras_on": dt / on_s,
            "capture_s": {k: v[0] for k, v in cap.items() if k != "cameras"},
            "capture_cpu_s": {k: v[1] for k, v in cap.items() if k != "cameras"},
            "capture_budget_cpu_s": budget,
            "capture_in_step_cpu_s": in_step,
        },
    )


if __name__ == "__main__":
    main()
