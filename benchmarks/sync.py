"""Table 4 in simulation: the pair's synchronisation error against ground truth, per sync mode.

    python -m benchmarks.sync [--json PATH] [--map straight] [--seconds 60] [--seeds 0]
        [--modes none,reflection,reflection+visual] [--jobs 1] [--policy KEY=VALUE ...]

The same walks (the scripted pipeline on each map and seed) are run with no synchronisation, with
reflection only (the paper's earlier method) and with reflection plus visual feedback; the error is
robot 2's torso pose in robot 1's frame minus the nominal, from the env's ground-truth infos,
sampled every 10 ms ("raw", the gait's lateral sway included) and averaged over 1 s windows (one
gait cycle of two 0.5 s steps, "gait-avg": the sway removed, what the synchronisation controls),
pooled over the episodes of a mode. ``--map`` takes one map or a comma-separated list and defaults
to ``configs/maps/straight.yaml`` (a 1 m straight carry); any env map works, and
``--map paper`` runs ``paper_1`` ... ``paper_5`` (the paper's own experiments). ``--policy``
overrides fields of ``ScriptedPolicyOptions`` in every walk (each mode sets ``sync``).

The yaw mean's standard error (``yaw SE``) is the gait-averaged windows' standard deviation over
the square root of their number: the windows are treated as independent, so it is a lower bound
where the error drifts slowly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baseline.policy import SYNC_MODES
from benchmarks.common import add_policy_argument, map_jobs, parser, policy_options, print_table, write_json
from benchmarks.paper_figures import TABLE4
from evaluation.episode import run_episode

PAPER = TABLE4


def _stats(err: np.ndarray) -> dict[str, float]:
    mean, std = err.mean(axis=0), err.std(axis=0)
    return {"x_mean": mean[0], "x_std": std[0], "y_mean": mean[1], "y_std": std[1], "yaw_mean": mean[2],
            "yaw_std": std[2], "samples": len(err)}  # fmt: skip


def _window_average(err: np.ndarray, window: int) -> np.ndarray:
    """Means over consecutive windows of ``window`` samples (10 ms each)."""
    n = len(err) // window
    return err[: n * window].reshape(n, window, 3).mean(axis=1) if n else err[:0]


def _episode(job: tuple[str, int, str, float, Any]) -> tuple[np.ndarray, dict]:
    """One walk: its sync error trace (N, 3) and its summary."""
    target, seed, mode, seconds, options = job
    m = run_episode(target, seed, "none", mode, seconds, progress=False, policy_options=options)
    err = np.array(m.trace["sync"]).reshape(-1, 3)
    yaw_mean = float(err[:, 2].mean()) if len(err) else float("nan")
    return err, {"map": target, "seed": seed, "termination": m.termination, "phase": m.phase,
                 "success": m.success, "time_s": m.time_s, "path_length_m": m.path_length_m,
                 "fell": m.fell, "yaw_mean": yaw_mean}  # fmt: skip


HEADER = ["mode", "source", "X mean [m]", "X std", "Y mean [m]", "Y std", "yaw mean [rad]", "yaw std",
          "yaw SE", "end"]  # fmt: skip


def _maps(arg: str) -> list[str]:
    if arg == "paper":
        return [f"paper_{i}" for i in range(1, 6)]
    return [m for m in arg.split(",") if m]


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--map", default="configs/maps/straight.yaml", help="map(s), comma-separated, or 'paper'")
    p.add_argument("--seconds", type=float, default=60.0, help="simulated time limit per walk [s]")
    p.add_argument("--seeds", default="0")
    p.add_argument("--modes", default=",".join(SYNC_MODES), help=f"comma-separated, of {SYNC_MODES}")
    p.add_argument("--jobs", type=int, default=1, help="walks run at once, one process each")
    add_policy_argument(p)
    args = p.parse_args()
    options = policy_options(p, args)
    maps = _maps(args.map)
    seeds = [int(s) for s in args.seeds.split(",")]
    modes = [m for m in args.modes.split(",") if m]
    unknown = sorted(set(modes) - set(SYNC_MODES))
    if unknown or not maps:
        p.error(f"unknown mode(s) {unknown}; choices: {list(SYNC_MODES)}" if unknown else "no map given")
    jobs = [  # every mode walks the same maps and seeds
        (target, seed, mode, args.seconds, options) for mode in modes for target in maps for seed in seeds
    ]
    done = map_jobs(_episode, jobs, args.jobs)
    results = {}
    rows = []
    episode_rows = []
    per_mode = len(maps) * len(seeds)
    for k, mode in enumerate(modes):
        walks = done[k * per_mode : (k + 1) * per_mode]
        errors = [e for e, _ in walks]
        summary = [s for _, s in walks]
        err = np.concatenate(errors)
        avg = np.concatenate([_window_average(e, 100) for e in errors])
        yaw_se = float(avg[:, 2].std() / np.sqrt(len(avg))) if len(avg) else float("nan")
        raw, gait_avg = _stats(err), _stats(avg)
        results[mode] = {"raw": raw, "gait_avg": gait_avg, "yaw_mean_se": yaw_se, "episodes": summary}
        ends = ",".join(sorted({s["termination"] or s["phase"] for s in summary}))
        paper = PAPER.get(mode)
        for source, st in (("sim raw", raw), ("sim gait-avg", gait_avg)):
            rows.append([mode, source, st["x_mean"], st["x_std"], st["y_mean"], st["y_std"], st["yaw_mean"],
                         st["yaw_std"], yaw_se, ends])  # fmt: skip
        if paper:
            rows.append([mode, "paper", *paper["x"], *paper["y"], *paper["yaw"], "", ""])
        episode_rows += [[mode, s["map"], s["seed"], s["termination"] or s["phase"], s["time_s"],
                          s["yaw_mean"]] for s in summary]  # fmt: skip
    if len(episode_rows) > len(modes):
        print_table("Walks", ["mode", "map", "seed", "end", "time [s]", "yaw mean [rad]"], episode_rows)
    print_table(
        f"Sync error (robot 2 in robot 1's frame minus nominal), maps {maps}, seeds {seeds}",
        HEADER,
        rows,
    )
    if args.policy:
        print(f"policy overrides: {' '.join(args.policy)}")
    write_json(args.json, {"maps": maps, "seeds": seeds, "modes": results, "paper": PAPER,
                           "policy_overrides": args.policy})  # fmt: skip


if __name__ == "__main__":
    main()
