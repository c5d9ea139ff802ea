"""The whole pipeline: success on the paper maps, on seeded generated maps, under faults; speed.

    python -m benchmarks.pipeline [--json PATH] [--generated 50] [--faults blackout,slip,moved,plain]
        [--max-seconds 150] [--skip-paper]

Runs ``baseline.evaluate.run_episode`` (the scripted pipeline, cameras on, one core) on
``paper_1`` ... ``paper_5``, on ``generated:SEED`` for the fixed seeds 1000 ... 1000 + N - 1, and on
``paper_1`` with each fault set; prints success, end cause, time, path length, mean velocity and the
real-time factor (simulated over wall-clock seconds) per episode and the success rates.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from baseline.evaluate import run_episode
from benchmarks.common import parser, print_table, write_json

GENERATED_SEED0 = 1000
"""First seed of the generated maps (fixed, so that every run measures the same rooms)."""


def _row(group: str, m) -> list:
    return [group, m.map, m.faults, m.success, m.termination or m.phase, m.time_s, m.path_length_m,
            m.mean_velocity, m.final_distance_m, m.real_time_factor]  # fmt: skip


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--generated", type=int, default=50, help="number of generated maps")
    p.add_argument("--faults", default="blackout,slip,moved,plain")
    p.add_argument("--max-seconds", type=float, default=150.0)
    p.add_argument("--skip-paper", action="store_true")
    args = p.parse_args()
    groups: dict[str, list] = {"paper": [], "generated": [], "faults": []}
    if not args.skip_paper:
        groups["paper"] = [
            run_episode(f"paper_{i}", 0, max_seconds=args.max_seconds, progress=False) for i in range(1, 6)
        ]
    groups["generated"] = [
        run_episode(f"generated:{GENERATED_SEED0 + k}", 0, max_seconds=args.max_seconds, progress=False)
        for k in range(args.generated)
    ]
    faults = [f for f in args.faults.split(",") if f]
    groups["faults"] = [
        run_episode("paper_1", 0, f, max_seconds=args.max_seconds, progress=False) for f in faults
    ]
    rows = [_row(g, m) for g, ms in groups.items() for m in ms]
    print_table(
        "Scripted pipeline episodes (ground-truth metrics; cameras on, one core)",
        ["group", "map", "faults", "success", "end", "time [s]", "path [m]", "v [m/s]", "left [m]", "RTF"],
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
    write_json(args.json, {"summary": summary, "episodes": records, "generated_seed0": GENERATED_SEED0})


if __name__ == "__main__":
    main()
