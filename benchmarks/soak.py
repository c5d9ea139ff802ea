"""Soak: the env with cameras on and the scripted pipeline in the loop, for a simulated hour or more.

    python -m benchmarks.soak [--simulated-seconds 3600] [--episode-seconds 120]
        [--maps paper_1,paper_4,generated:2005] [--seed 0] [--json PATH]

One env per map is built once and reset again and again (episodes rotate over the maps, each at
most ``--episode-seconds`` long), every reset with its own seed, the protocol's start jitter and
random faults: a random subset of foot slip, a camera blackout and sensor noise, each given as
ranges that the env draws from the reset seed. Counts the exceptions (an episode that raises is
recorded and the next one starts), the ticks with a NaN or an infinite value in an observation
or in the policy's action, and samples the resident memory after every episode. The memory growth
is the least-squares slope of the resident memory against the simulated time, over the episodes
after the first (the first pays for compilation and the renderer) [MB per simulated hour].
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from typing import Any

import numpy as np

from benchmarks.common import parser, print_table, use_one_core, write_json
from benchmarks.robustness import POSTURE_JITTER, START_JITTER

FAULT_CHOICES: dict[str, dict[str, Any]] = {
    "slip": {"faults": {"foot_slip": [((2.0, 30.0), (40.0, 60.0), (0.1, 0.5))]}},
    "blackout": {"faults": {"camera_blackouts": [((5.0, 40.0), (45.0, 50.0))]}},
    "encoders": {"faults": {"encoder_noise_std": (0.0, 0.001)}},
    "cameras": {
        "faults": {
            "depth_noise_std": (0.0, 0.003),
            "image_noise_std": (0.0, 4.0),
            "depth_edge_dropout": (0.0, 0.5),
        }
    },  # fmt: skip
    "imu": {"gyro_noise_std": 0.005, "accel_noise_std": 0.1, "angle_noise_std": 0.005},
}
"""The fault groups an episode draws a random subset of (ranges drawn by the env at reset)."""


def resident_mb() -> float:
    """This process's resident memory [MB] (``/proc/self/statm``)."""
    import os

    with open("/proc/self/statm", encoding="ascii") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


def episode_options(rng: np.random.Generator) -> tuple[list[str], dict[str, Any]]:
    """A random subset of ``FAULT_CHOICES`` merged into reset options, with the protocol's jitter."""
    chosen = [name for name in FAULT_CHOICES if rng.random() < 0.5]
    options: dict[str, Any] = {"start_jitter": START_JITTER, "posture_jitter": POSTURE_JITTER}
    faults: dict[str, Any] = {}
    for name in chosen:
        part = dict(FAULT_CHOICES[name])
        faults.update(part.pop("faults", {}))
        options.update(part)
    options["faults"] = faults
    return chosen, options


def _finite(obs: dict[str, Any]) -> bool:
    for agent_obs in obs.values():
        for key, value in agent_obs.items():
            if key != "rgb" and not np.all(np.isfinite(value)):
                return False
    return True


def run_episode(env: Any, seed: int, options: dict[str, Any], seconds: float) -> dict[str, Any]:
    """One soak episode on a reused env: its simulated time, NaN ticks and end."""
    from baseline.policy import ScriptedPolicy

    obs, _ = env.reset(seed=seed, options=options)
    policy = ScriptedPolicy.for_env(env)
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    nan_ticks, end = 0, "time limit"
    infos: dict[str, Any] = {}
    while env.agents and env.data.time < seconds:
        action = policy.act(obs)
        if not all(np.all(np.isfinite(a)) for a in action.values()):
            nan_ticks += 1
            action = {a: obs[a]["joint_pos"] for a in action}  # hold, so that the soak goes on
        obs, _, _, _, infos = env.step(action)
        nan_ticks += not _finite(obs)
    if infos and not env.agents:
        end = next(iter(infos.values()))["termination"] or "truncated"
    return {"simulated_s": float(env.data.time), "nan_ticks": nan_ticks, "end": end}


def soak(maps: list[str], simulated_seconds: float, episode_seconds: float, seed: int) -> dict[str, Any]:
    """Runs episodes until ``simulated_seconds`` have been simulated; the records and the figures."""
    from envs import cotransport_v1

    rng = np.random.default_rng(seed)
    envs = {m: cotransport_v1.parallel_env(map=m, max_cycles=int(round(episode_seconds * 100)) + 1)
            for m in maps}  # fmt: skip
    records: list[dict[str, Any]] = []
    total, k, start = 0.0, 0, time.perf_counter()
    while total < simulated_seconds:
        map_name = maps[k % len(maps)]
        chosen, options = episode_options(rng)
        record: dict[str, Any] = {"episode": k, "map": map_name, "seed": seed * 100_000 + k, "faults": chosen}
        try:
            record.update(run_episode(envs[map_name], record["seed"], options, episode_seconds))
            record["exception"] = None
        except Exception as exc:  # noqa: BLE001 - the soak counts every failure and goes on
            record.update(simulated_s=float(envs[map_name].data.time), nan_ticks=0, end="exception",
                          exception="".join(traceback.format_exception_only(exc)).strip())  # fmt: skip
        total += record["simulated_s"]
        record.update(total_simulated_s=total, rss_mb=resident_mb(), wall_s=time.perf_counter() - start)
        records.append(record)
        print(f"  {k} {map_name} {','.join(chosen) or 'clean'}: {record['end']} at "
              f"{record['simulated_s']:.0f} s (total {total:.0f} s, {record['rss_mb']:.0f} MB)",
              flush=True)  # fmt: skip
        k += 1
    for env in envs.values():
        env.close()
    return {"episodes": records, **figures(records)}


def figures(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Exceptions, NaN ticks, simulated time and the memory growth of a soak's records."""
    later = records[1:]
    growth = math.nan
    if len(later) >= 2:
        hours = np.array([r["total_simulated_s"] for r in later]) / 3600.0
        rss = np.array([r["rss_mb"] for r in later])
        growth = float(np.polyfit(hours, rss, 1)[0]) if np.ptp(hours) > 0 else math.nan
    return {
        "episodes_run": len(records),
        "simulated_s": float(sum(r["simulated_s"] for r in records)),
        "wall_s": float(records[-1]["wall_s"]) if records else 0.0,
        "exceptions": sum(r["exception"] is not None for r in records),
        "nan_ticks": int(sum(r["nan_ticks"] for r in records)),
        "rss_first_mb": records[0]["rss_mb"] if records else math.nan,
        "rss_last_mb": records[-1]["rss_mb"] if records else math.nan,
        "memory_growth_mb_per_simulated_hour": growth,
    }


def main(argv: list[str] | None = None) -> None:
    """Command line entry point."""
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--simulated-seconds", type=float, default=3600.0, help="simulated time to soak for [s]")
    p.add_argument("--episode-seconds", type=float, default=120.0, help="longest episode [s]")
    p.add_argument("--maps", default="paper_1,paper_4,generated:2005", help="comma-separated maps")
    p.add_argument("--seed", type=int, default=0, help="seeds the fault choices and the reset seeds")
    args = p.parse_args(argv)
    if args.simulated_seconds <= 0 or args.episode_seconds <= 0:
        p.error("--simulated-seconds and --episode-seconds must be > 0")
    use_one_core()
    result = soak([m for m in args.maps.split(",") if m], args.simulated_seconds, args.episode_seconds,
                  args.seed)  # fmt: skip
    print_table(
        "Soak (cameras on, scripted pipeline, random faults per reset)",
        ["episodes", "simulated [s]", "wall [s]", "exceptions", "NaN ticks", "RSS first [MB]",
         "RSS last [MB]", "growth [MB / simulated h]"],
        [[result["episodes_run"], result["simulated_s"], result["wall_s"], result["exceptions"],
          result["nan_ticks"], result["rss_first_mb"], result["rss_last_mb"],
          result["memory_growth_mb_per_simulated_hour"]]],
    )  # fmt: skip
    for r in result["episodes"]:
        if r["exception"]:
            print(f"episode {r['episode']} ({r['map']}, seed {r['seed']}): {r['exception']}")
    from benchmarks.common import commit

    command = "python -m benchmarks.soak " + " ".join(sys.argv[1:] if argv is None else argv)
    write_json(args.json, {"command": command, "commit": commit(), **result})


if __name__ == "__main__":
    main()
