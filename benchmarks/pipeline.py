"""The whole pipeline: success on the paper maps, on seeded generated maps, under faults; speed.

    python -m benchmarks.pipeline [--json PATH] [--generated 50] [--faults blackout,slip,moved,plain]
        [--max-seconds 300] [--skip-paper] [--jobs 1] [--generated-start 0] [--policy KEY=VALUE ...]
        [--paper-faults none] [--seeds 0] [--env KEY=VALUE ...]

Runs ``evaluation.episode.run_episode`` (the scripted pipeline, cameras on) on
``paper_1`` ... ``paper_5``, on ``generated:SEED`` for the fixed seeds 1000 ... 1000 + N - 1 (or a later
slice of them with ``--generated-start``, to split the 50 maps over runs), and on
``paper_1`` with each fault set; prints success, end cause, time, path length, mean velocity, the
distance left to the goal, the estimate's error, the closest approach to an obstacle or a wall
("clear", ``EpisodeMetrics.min_clearance_m``, capped at 30 cm), how far the table strayed from its
plan ("track", ``track_error_max_m``) and the real-time factor (simulated over wall-clock seconds)
per episode and the success rates.
``--policy`` overrides fields of ``ScriptedPolicyOptions`` for every episode (the defaults
otherwise; the JSON records them). ``--paper-faults`` runs the paper maps under each listed fault
set (``noise``: encoder, image and depth noise, which the reset seed draws) and ``--seeds`` runs
every episode once per reset seed (the seed only draws the faults' noise: without noise, seeds give
the same episode). ``--env`` sets ``cotransport_v1`` options for every episode (a camera rate,
a latency). With
``--jobs N`` the episodes run in N processes at once: the outcomes are the same as with one.
Every episode runs on one core (``benchmarks.common.use_one_core``: the process pinned to it,
the renderer and OpenCV single-threaded), so with ``--jobs N`` use at most N idle cores.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from benchmarks.common import (
    add_env_argument,
    add_policy_argument,
    env_options,
    map_jobs,
    parser,
    policy_options,
    print_table,
    write_json,
)
from evaluation.episode import FAULTS, run_episode

HEADER = ["group", "map", "faults", "seed", "success", "end", "time [s]", "path [m]", "v [m/s]", "left [m]",
          "est err [m]", "clear [cm]", "track [cm]", "RTF"]  # fmt: skip

GENERATED_SEED0 = 1000
"""First seed of the generated maps (fixed, so that every run measures the same rooms)."""


def _row(group: str, m) -> list:
    return [group, m.map, m.faults, m.seed, m.success, m.termination or m.phase, m.time_s, m.path_length_m,
            m.mean_velocity, m.final_distance_m, m.estimate_error_m, 100 * m.min_clearance_m,
            100 * m.track_error_max_m, m.real_time_factor]  # fmt: skip


def _episode(job: tuple[str, int, str, float, Any, dict[str, Any]]):
    map_name, seed, fault, max_seconds, options, env = job
    m = run_episode(map_name, seed, fault, options.sync, max_seconds, progress=False, policy_options=options,
                    env_options=env)  # fmt: skip
    m.trace = {}  # the per-tick traces stay in the worker (plots are ``evaluation.evaluate``'s)
    return m


def main() -> None:  # long: a CLI read top to bottom
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--generated", type=int, default=50, help="number of generated maps")
    p.add_argument("--faults", default="blackout,slip,moved,plain")
    p.add_argument("--max-seconds", type=float, default=300.0)
    p.add_argument("--skip-paper", action="store_true")
    p.add_argument("--jobs", type=int, default=1, help="episodes run at once, one process each")
    p.add_argument("--generated-start", type=int, default=0, help="index of the first generated map")
    p.add_argument("--paper-faults", default="none", help="fault sets the paper maps run under")
    p.add_argument("--seeds", default="0", help="comma-separated reset seeds, each episode once per seed")
    add_policy_argument(p)
    add_env_argument(p)
    args = p.parse_args()
    options = policy_options(p, args)
    env = env_options(p, args)
    faults = [f for f in args.faults.split(",") if f]
    paper_faults = [f for f in args.paper_faults.split(",") if f]
    for f in faults + paper_faults:
        if f not in FAULTS:
            p.error(f"unknown fault set {f!r}; choices: {', '.join(sorted(FAULTS))}")
    try:
        seeds = [int(v) for v in args.seeds.split(",")]
    except ValueError:
        p.error(f"--seeds must be comma-separated integers, got {args.seeds!r}")
    seconds = args.max_seconds
    paper = [] if args.skip_paper else [f"paper_{i}" for i in range(1, 6)]
    generated = [
        f"generated:{GENERATED_SEED0 + k}"
        for k in range(args.generated_start, args.generated_start + args.generated)
    ]
    jobs: dict[str, list[tuple[str, int, str, float, Any, dict[str, Any]]]] = {
        ("paper" if f == "none" else f"paper/{f}"): [
            (m, s, f, seconds, options, env) for m in paper for s in seeds
        ]
        for f in paper_faults
    }
    jobs["generated"] = [(m, s, "none", seconds, options, env) for m in generated for s in seeds]
    jobs["faults"] = [("paper_1", s, f, seconds, options, env) for f in faults for s in seeds]
    flat = [j for js in jobs.values() for j in js]
    results = map_jobs(_episode, flat, args.jobs, one_core=True)
    groups: dict[str, list] = {}
    k = 0
    for g, js in jobs.items():
        groups[g], k = results[k : k + len(js)], k + len(js)
    rows = [_row(g, m) for g, ms in groups.items() for m in ms]
    print_table(
        "Scripted pipeline episodes (ground-truth metrics; cameras on, one core)",
        HEADER,
        rows,
    )
    summary = {}
    for g, ms in groups.items():
        if ms:
            summary[g] = {"episodes": len(ms), "success_rate": float(np.mean([m.success for m in ms])),
                          "median_rtf": float(np.median([m.real_time_factor for m in ms]))}  # fmt: skip
            print(f"{g}: {sum(m.success for m in ms)}/{len(ms)} delivered, median real-time factor "
                  f"{summary[g]['median_rtf']:.2f}")  # fmt: skip
    records = {
        g: [{k: v for k, v in asdict(m).items() if k != "trace"} for m in ms] for g, ms in groups.items()
    }
    if args.policy:
        print(f"policy overrides: {' '.join(args.policy)}")
    if args.env:
        print(f"env overrides: {' '.join(args.env)}")
    write_json(args.json, {"summary": summary, "episodes": records, "generated_seed0": GENERATED_SEED0,
                           "policy_overrides": args.policy, "env_overrides": env})  # fmt: skip


if __name__ == "__main__":
    main()
