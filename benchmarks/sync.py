"""Table 4 in simulation: the pair's synchronisation error against ground truth, per sync mode.

    python -m benchmarks.sync [--json PATH] [--map straight] [--seconds 60] [--seeds 0]

The same walk (the scripted pipeline on one map and seed) is run with no synchronisation, with
reflection only (the paper's earlier method) and with reflection plus visual feedback; the error is
robot 2's torso pose in robot 1's frame minus the nominal, from the env's ground-truth infos,
sampled every 10 ms ("raw", the gait's lateral sway included) and averaged over 1 s windows (one
gait cycle of two 0.5 s steps, "gait-avg": the sway removed, what the synchronisation controls).
``--map`` defaults to ``configs/maps/straight.yaml`` (a 1 m straight carry);
any env map works.
"""

from __future__ import annotations

import numpy as np

from baseline.evaluate import run_episode
from benchmarks.common import parser, print_table, write_json

PAPER = {
    "reflection": {"x": (5.14e-2, 6.51e-2), "y": (-2.44e-2, 3.21e-2), "yaw": (4.10e-4, 3.43e-2)},
    "reflection+visual": {"x": (7.34e-3, 1.21e-2), "y": (-1.14e-3, 1.09e-2), "yaw": (3.81e-4, 2.03e-3)},
}


def _stats(err: np.ndarray) -> dict[str, float]:
    mean, std = err.mean(axis=0), err.std(axis=0)
    return {"x_mean": mean[0], "x_std": std[0], "y_mean": mean[1], "y_std": std[1], "yaw_mean": mean[2],
            "yaw_std": std[2], "samples": len(err)}  # fmt: skip


def _window_average(err: np.ndarray, window: int) -> np.ndarray:
    """Means over consecutive windows of ``window`` samples (10 ms each)."""
    n = len(err) // window
    return err[: n * window].reshape(n, window, 3).mean(axis=1) if n else err[:0]


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--map", default="configs/maps/straight.yaml")
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--seeds", default="0")
    args = p.parse_args()
    target = args.map
    seeds = [int(s) for s in args.seeds.split(",")]
    results = {}
    rows = []
    for mode in ("none", "reflection", "reflection+visual"):
        errors = []
        summary = []
        for seed in seeds:
            m = run_episode(target, seed, "none", mode, args.seconds, progress=False)
            errors.append(np.array(m.trace["sync"]))
            summary.append({"termination": m.termination, "phase": m.phase, "time_s": m.time_s,
                            "path_length_m": m.path_length_m, "fell": m.fell})  # fmt: skip
        err = np.concatenate(errors) if errors else np.zeros((0, 3))
        avg = np.concatenate([_window_average(e, 100) for e in errors]) if errors else np.zeros((0, 3))
        results[mode] = {"raw": _stats(err), "gait_avg": _stats(avg), "episodes": summary}
        paper = PAPER.get(mode)
        for source, e in (("sim raw", err), ("sim gait-avg", avg)):
            st = _stats(e)
            rows.append([mode, source, st["x_mean"], st["x_std"], st["y_mean"], st["y_std"], st["yaw_mean"],
                         st["yaw_std"], summary[0]["termination"]])  # fmt: skip
        if paper:
            rows.append([mode, "paper", *paper["x"], *paper["y"], *paper["yaw"], ""])
    print_table(
        f"Sync error (robot 2 in robot 1's frame minus nominal), map {args.map}, seeds {seeds}",
        ["mode", "source", "X mean [m]", "X std", "Y mean [m]", "Y std", "yaw mean [rad]", "yaw std", "end"],
        rows,
    )
    write_json(args.json, {"map": args.map, "seeds": seeds, "modes": results, "paper": PAPER})


if __name__ == "__main__":
    main()
