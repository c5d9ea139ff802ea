"""Time of one whole-body control tick per robot: kinematics plus both QP levels (Eq. 16-17).

A single Nao walks forward in MuJoCo (``cotransport_v1``); every tick the whole-body QP step
(Pinocchio kinematics and Jacobians, task rows, Eq. 17 bounds, both proxsuite levels, integration)
is timed on its own in the loop, then again replayed on the recorded ticks without the simulator
in between (MuJoCo's working set evicts the controller's from the caches in the loop), and the whole
``WalkingController`` tick (estimation, preview control, compliance feed-forward included) is timed
in the loop. Goal: a median <= 150 us for the QP tick, judged on the in-loop median of the default
configuration (the replayed median is reported beside it). Two configurations: the default (each
level's exact closed form, proxsuite for a level whenever a bound binds: ``proxsuite_ticks`` counts
those ticks) and ``CascadeOptions(closed_form=False)``, proxsuite solving both levels every tick.

    python -m benchmarks.wbc_speed --json runs/wbc_speed.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from baseline.control.cascade import CascadeOptions
from baseline.control.wbc import WholeBodyController
from baseline.locomotion.walking import WalkingController, WalkingOptions
from benchmarks.walking import EnvRobots, straight_trajectory
from envs.robot import joint_velocity_limits


def measure(seconds: float = 6.0, closed_form: bool = True) -> dict:
    """Walk for ``seconds`` and time every tick (``closed_form``: ``CascadeOptions.closed_form``)."""
    sim = EnvRobots(1)
    obs = sim.reset()
    base = WalkingOptions()
    wbc = replace(base.wbc, cascade=CascadeOptions(closed_form=closed_form))
    ctrl = WalkingController(options=replace(base, wbc=wbc))
    ctrl.reset(obs["r1"])
    ctrl.set_trajectory(*straight_trajectory((0.5, 0.0, 0.0)))
    wbc_step = ctrl.wbc.step
    wbc_times: list[float] = []
    iterations: list[tuple[int, int]] = []

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        res = wbc_step(*args, **kwargs)
        wbc_times.append(time.perf_counter() - t0)
        iterations.append(res.qp.iterations)
        return res

    recorded = []

    def timed_and_recorded(q, ref, hand_task=True):
        recorded.append((np.array(q), ref, hand_task))
        return timed(q, ref, hand_task)

    ctrl.wbc.step = timed_and_recorded
    tick_times = []
    while ctrl.time < seconds:
        t0 = time.perf_counter()
        out = ctrl.step(obs["r1"])
        tick_times.append(time.perf_counter() - t0)
        obs = sim.step({"r1": out.action})
    # Replay: the same ticks again on a fresh controller, without the simulator in between
    # (MuJoCo evicts the controller's data from the caches in the loop above).
    fresh = WholeBodyController(ctrl.model, joint_velocity_limits(), ctrl.options.wbc)
    replay = []
    for _ in range(3):
        for q, ref, hand_task in recorded:
            t0 = time.perf_counter()
            fresh.step(q, ref, hand_task)
            replay.append(time.perf_counter() - t0)
    replay_us = np.array(replay[len(recorded) :]) * 1e6
    wbc = np.array(wbc_times[50:]) * 1e6  # skip warm-up
    tick = np.array(tick_times[50:]) * 1e6
    its = np.array(iterations[50:])
    return {
        "ticks": int(wbc.size),
        "wbc_median_us": float(np.median(wbc)),
        "wbc_replay_median_us": float(np.median(replay_us)),
        "wbc_p90_us": float(np.percentile(wbc, 90)),
        "controller_tick_median_us": float(np.median(tick)),
        "controller_tick_p90_us": float(np.percentile(tick, 90)),
        "level1_iterations_median": float(np.median(its[:, 0])),
        "level2_iterations_median": float(np.median(its[:, 1])),
        "proxsuite_ticks": int(np.count_nonzero(its.sum(axis=1))),
        "goal_wbc_median_le_150us": bool(np.median(wbc) <= 150.0),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--seconds", type=float, default=6.0, help="simulated walking time [s]")
    args = parser.parse_args()
    r = {
        "default": measure(args.seconds, closed_form=True),
        "proxsuite_every_tick": measure(args.seconds, closed_form=False),
    }
    try:
        r["load_average_1min"] = os.getloadavg()[0]
        r["cpu_count"] = os.cpu_count()
    except OSError:
        pass
    print(f"{'quantity':34s} {'default':>12s} {'proxsuite':>12s}")
    a, b = r["default"], r["proxsuite_every_tick"]
    for key in a:
        fa = f"{a[key]:12.1f}" if isinstance(a[key], float) else f"{a[key]!s:>12s}"
        fb = f"{b[key]:12.1f}" if isinstance(b[key], float) else f"{b[key]!s:>12s}"
        print(f"{key:34s} {fa} {fb}")
    print(
        "goal (in-loop median of the default <= 150 us):",
        "met" if a["goal_wbc_median_le_150us"] else "not met",
    )
    print(f"machine: {r.get('cpu_count')} CPUs, 1-min load average {r.get('load_average_1min', 0):.2f}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        with open(args.json, "w") as f:
            json.dump(r, f, indent=2)


if __name__ == "__main__":
    main()
