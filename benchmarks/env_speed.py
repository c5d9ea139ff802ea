"""Env speed: ``cotransport_v1`` steps per second with cameras off and on, against raw physics.

    python -m benchmarks.env_speed [--json PATH] [--steps 1000] [--map paper_1] [--repeats 3]

Raw physics = ``mj_step`` x ``substeps`` on the same compiled model, in the same run, with the same
servo targets (the standing pair). Overhead = env time per step / raw time per step - 1. Cameras on
is measured in several head-camera modes (``camera_latency_ticks`` / ``camera_threads``): drawn on
the env's thread (the default), on a worker thread while the physics goes on (the frame delivered
one tick later, or six: the longest delay under the 15 Hz frame period), and with the two views
drawn side by side on two workers. Those modes only buy wall-clock time
where a core is free, so the run also probes how many cores the process gets (two threads of
``mj_step`` against one, before every repeat). The head-camera capture (both robots' RGB-D frames
at one instant) is broken down into its parts: scene update, rasterisation (OpenGL, llvmpipe
without a GPU), read-back, depth conversion.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks.common import parser, print_table, write_json  # noqa: E402
from envs import cotransport_v1  # noqa: E402
from envs.robot import nominal_posture  # noqa: E402

MODES = (  # (camera_latency_ticks, camera_threads, label)
    (0, 0, "drawn on the env's thread"),
    (1, 1, "1 worker, 1 tick late"),
    (6, 1, "1 worker, 6 ticks late"),
    (0, 2, "2 workers (a view each)"),
)
"""The head-camera modes measured; the first is the env's default."""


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


def cores_available(env, nstep: int = 1500) -> float:
    """How many cores this process gets now: ``2 x`` one thread's ``mj_step`` time / two threads'.

    2: a second core is free (work on a worker thread can overlap); 1: the process shares one.
    """
    model = env.model

    def run() -> None:
        data = mujoco.MjData(model)
        env.scene.reset(data)
        mujoco.mj_step(model, data, nstep=nstep)  # the bindings release the GIL in mj_step

    start = time.perf_counter()
    run()
    one = time.perf_counter() - start
    threads = [threading.Thread(target=run) for _ in range(2)]
    start = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return 2.0 * one / (time.perf_counter() - start)


def time_capture(env, repeats: int = 30) -> dict[str, Any]:  # long: one measurement, top to bottom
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


def main() -> None:  # long: a CLI read top to bottom
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--map", default="paper_1")
    p.add_argument("--repeats", type=int, default=3, help="interleaved repeats; the best counts")
    args = p.parse_args()
    off = cotransport_v1.parallel_env(map=args.map, cameras=False, max_cycles=10**6)
    modes = [
        cotransport_v1.parallel_env(
            map=args.map, cameras=True, max_cycles=10**6, camera_latency_ticks=lat, camera_threads=thr
        )
        for lat, thr, _ in MODES
    ]
    on = modes[0]
    # Interleave the measurements so that machine noise hits all of them alike.
    raw, t_off, t_modes, cores = [], [], [[] for _ in MODES], []
    for _ in range(args.repeats):
        cores.append(cores_available(off))
        raw.append(time_raw(off, args.steps))
        t_off.append(time_env(off, args.steps))
        for k, env in enumerate(modes):
            t_modes[k].append(time_env(env, args.steps))
    # Best of the repeats, wall clock and CPU time (the process's, llvmpipe's and the workers'
    # threads included): on a shared machine the CPU time is the steadier figure.
    (raw_s, raw_c), (off_s, off_c), *best = (
        (min(w for w, _ in t), min(c for _, c in t)) for t in (raw, t_off, *t_modes)
    )
    on_s, on_c = best[0]
    dt = off.options.control_dt
    rate = on.options.camera_rate_hz

    def row(name: str, wall: float, cpu: float) -> list[Any]:
        return [name, 1 / wall, dt / wall, wall / raw_s - 1, wall * 1e6, cpu * 1e6, cpu / raw_c - 1]

    rows = [row("raw mj_step x substeps", raw_s, raw_c), row("env, cameras off", off_s, off_c)]
    for (_, _, label), (w, c) in zip(MODES, best, strict=True):
        rows.append(row(f"cameras on ({rate:g} Hz), {label}", w, c))
    print_table(
        f"cotransport_v1 speed on {args.map} (best of {args.repeats} x {args.steps} steps; cores "
        f"free to this process per repeat: {' '.join(f'{c:.2f}' for c in cores)})",
        ["case", "steps/s", "real-time factor", "overhead vs raw", "us/step", "CPU us/step", "CPU overhead"],
        rows,
    )
    print_table(
        "cameras on / cameras off, per head-camera mode (goal: <= 2x)",
        ["mode", "camera_latency_ticks", "camera_threads", "wall ratio", "CPU ratio"],
        [[lb, lat, thr, w / off_s, c / off_c] for (lat, thr, lb), (w, c) in zip(MODES, best, strict=True)],
    )
    print(
        f"\ncameras on / cameras off (default mode): {on_s / off_s:.2f}x the time per step "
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
    for env in (off, *modes):
        env.close()
    write_json(
        args.json,
        {
            "map": args.map,
            "steps": args.steps,
            "cores_available": cores,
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
            "camera_modes": [
                {
                    "camera_latency_ticks": lat,
                    "camera_threads": thr,
                    "label": label,
                    "us_per_step": w * 1e6,
                    "cpu_us_per_step": c * 1e6,
                    "on_over_off": w / off_s,
                    "cpu_on_over_off": c / off_c,
                }
                for (lat, thr, label), (w, c) in zip(MODES, best, strict=True)
            ],
            "capture_s": {k: v[0] for k, v in cap.items() if k != "cameras"},
            "capture_cpu_s": {k: v[1] for k, v in cap.items() if k != "cameras"},
            "capture_budget_cpu_s": budget,
            "capture_in_step_cpu_s": in_step,
        },
    )


if __name__ == "__main__":
    main()
