"""A residual PPO agent trained on top of the scripted pipeline, compared with the pipeline alone.

    python -m benchmarks.residual [--json PATH] [--map configs/maps/straight.yaml] [--timesteps 20000]
        [--max-cycles 2500] [--faults none] [--eval-episodes 1] [--residual-scale 0.05] [--seed 0]
        [--base scripted] [--out runs/agents/residual_bench]

``agents.compare.train`` on ``agents.residual.ResidualEnv``: the base policy (``--base scripted``,
the paper's pipeline with its cameras, calibrated as ``baseline.evaluate`` does it) proposes both
robots' joint targets every 10 ms tick and PPO adds a residual of at most ``--residual-scale`` rad
per joint, learning from the env's shared reward. Then both are evaluated on the same seeded
episodes: the pipeline alone (a zero residual) and the pipeline with the trained residual (PPO's
deterministic action). The table gives, per policy, the episodes delivered, the mean return, the
mean episode length, the distance left to the goal and the mean sync error (ground truth from the
env's infos, metrics only). The seeds differ only under a fault set that draws noise
(``--faults noise``); without one a single evaluation episode says it all.

The default map is the 1 m straight carry of ``benchmarks.sync`` (about 19 s an episode), so the
default 20000 steps are about ten episodes: a small budget, sized for this 2-core machine (a few
minutes), not a claim about what residual learning can reach.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from agents.compare import BASES, TrainOptions, train
from benchmarks.common import parser, print_table, use_one_core, write_json


def summary_rows(result: dict[str, Any]) -> list[list[Any]]:
    """One table row per policy from ``agents.compare.train``'s result.

    Args:
        result: the dict ``train`` returns.

    Returns:
        Rows: policy, episodes, delivered, mean return, mean ticks, distance to goal [m], sync X
        [mm], sync Y [mm], sync yaw [mrad], the episodes' ends.
    """
    rows = []
    for key, label in (("base", result["base"]), ("residual", result["base"] + " + residual")):
        episodes = result["episodes"][key]
        delivered = f"{sum(e['end'] == 'goal_reached' for e in episodes)}/{len(episodes)}"
        fields = ("episode_return", "ticks", "distance_to_goal", "sync_x_mm", "sync_y_mm", "sync_yaw_mrad")
        ret, ticks, to_goal, x, y, yaw = (float(np.mean([e[f] for e in episodes])) for f in fields)
        ends = ",".join(sorted({e["end"] for e in episodes}))
        rows.append([label, len(episodes), delivered, ret, ticks / 100.0, to_goal, x, y, yaw, ends])
    return rows


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Command line entry point; returns the figures it prints."""
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--map", default="configs/maps/straight.yaml")
    p.add_argument("--base", default="scripted", choices=list(BASES))
    p.add_argument("--timesteps", type=int, default=20000)
    p.add_argument("--max-cycles", type=int, default=2500)
    p.add_argument("--faults", default="none", help="a fault set of baseline.evaluate.FAULTS")
    p.add_argument("--eval-episodes", type=int, default=1)
    p.add_argument("--residual-scale", type=float, default=0.05)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("runs/agents/residual_bench"))
    args = p.parse_args(argv)
    core = use_one_core()
    options = TrainOptions(
        base=args.base, map=args.map, timesteps=args.timesteps, max_cycles=args.max_cycles,
        residual_scale=args.residual_scale, seed=args.seed, faults=args.faults,
        n_steps=min(512, args.timesteps),
    )  # fmt: skip
    result = train(options, args.out, args.eval_episodes)
    rows = summary_rows(result)
    print_table(
        f"Residual PPO on {args.base}: {args.map}, faults {args.faults}, {args.timesteps} steps "
        f"({args.timesteps / 100:.0f} s simulated) trained in {result['train_s']:.0f} s on core {core}, "
        f"residual at most {args.residual_scale} rad",
        ["policy", "episodes", "delivered", "mean return", "time [s]", "to goal [m]", "sync X [mm]",
         "sync Y [mm]", "sync yaw [mrad]", "ends"],
        rows,
    )  # fmt: skip
    ends = ", ".join(f"{n} {end}" for end, n in result["training_episodes"].items()) or "none finished"
    print(f"\ntraining episodes: {ends}")
    figures = {**result, "core": core, "rows": rows}
    write_json(args.json, figures)
    return figures


if __name__ == "__main__":
    main()
