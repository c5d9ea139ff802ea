"""Robustness: the scripted pipeline's success rate over seeded, randomised episodes, with intervals.

    python -m benchmarks.robustness [--maps paper] [--seeds 100-102] [--faults none,realistic]
        [--policy KEY=VALUE ...] [--env KEY=VALUE ...] [--compare KEY=VALUE ...] [--jobs 2]
        [--backend process|ray] [--address ADDRESS] [--max-seconds 300] [--json PATH]

Each episode is ``evaluation.episode.run_episode`` (cameras on, one core) on a map, a reset seed and a
named fault set (``envs.fault_sets``), with the frozen protocol's start jitter (+-5 cm, +-5 cm,
+-0.05 rad) and posture jitter (0.01 rad), all drawn from the reset seed. An episode succeeds when
the env delivers the table: settled within 10 cm and 0.25 rad of the goal for 2 s, with no fall,
collision or broken grasp (``cotransport_v1``).

Seeds: 0-99 are tuning seeds (tune on them); 100 and up are report seeds (the protocol reports
100-109 on the paper maps, and seed 100 on the rooms ``generated:2000`` ... ``generated:2019``).
The default run (paper maps x seeds 100-102, clean and ``realistic``: 30 episodes, two at once) is
a quick look of about an hour on 2 cores.

``--maps``: comma-separated names, ``paper`` (paper_1 ... paper_5), ``generated:N`` or a range
``generated:2000-2019``, or a region of a ROS map, ``ros:PATH[@X0,Y0,X1,Y1][@start=X,Y,YAW]
[@goal=X,Y,YAW]`` (``envs.maps.region``). ``--seeds``: comma-separated, or ranges ``100-109``. ``--faults``:
comma-separated named fault sets, ``none`` included. ``--compare KEY=VALUE`` runs a second policy
variant (``ScriptedPolicyOptions`` overrides on top of ``--policy``) on the same episodes and prints
the paired table with an exact McNemar test.

Prints per map and overall: success with a Wilson 95 % interval, the causes of failure, the median
and 90th percentile of the final error (delivered episodes), the minimum clearance, the maximum
tracking error, the time and the real-time factor; and the run's wall time. With ``--json`` every
episode's record is written as it ends (with the commit, the CPU and its wall time); a run given an
existing file skips the episodes it holds, so a stopped run resumes where it was. ``--backend ray``
runs the episodes as Ray tasks, on a local cluster of ``--jobs`` CPUs or on the cluster at
``--address`` (``benchmarks.backends``).
"""

from __future__ import annotations

import enum
import json
import math
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from benchmarks.backends import Backend, BackendOptions, run_jobs
from benchmarks.common import (
    add_env_argument,
    add_policy_argument,
    commit,
    env_options,
    machine_description,
    parser,
    policy_options,
    print_table,
)
from benchmarks.stats import paired_table, quantile, wilson_interval

START_JITTER = (0.05, 0.05, 0.05)
"""The protocol's start jitter bounds (dx, dy, dtheta) [m, m, rad]."""
POSTURE_JITTER = 0.01
"""The protocol's posture jitter bound [rad]: a few millimetres at the feet, a visible sway."""
REPORT_SEED0 = 100
"""Report seeds are this and up; tuning seeds are below it."""
PAPER_MAPS = tuple(f"paper_{i}" for i in range(1, 6))
BASE, COMPARE = "base", "compare"


class Outcome(enum.StrEnum):
    """How an episode ended."""

    DELIVERED = "delivered"
    COLLISION = "collision"
    FALL = "fall"
    GRASP_BROKEN = "grasp_broken"
    DIVERGED = "simulation_diverged"
    STOPPED = "stopped"  # no safe path: the pair stood and gave up
    ARRIVED_OFF_GOAL = "arrived_off_goal"  # the pair believed it arrived, outside the tolerances
    TIMEOUT = "timeout"


def outcome(m: Any) -> Outcome:
    """The outcome of an ``EpisodeMetrics``."""
    if m.success:
        return Outcome.DELIVERED
    for o in (Outcome.COLLISION, Outcome.FALL, Outcome.GRASP_BROKEN, Outcome.DIVERGED):
        if m.termination == o.value:
            return o
    if m.collisions:
        return Outcome.COLLISION
    if m.phase == "stopped":
        return Outcome.STOPPED
    if m.phase == "arrived":
        return Outcome.ARRIVED_OFF_GOAL
    return Outcome.TIMEOUT


def parse_seeds(text: str) -> list[int]:
    """``"100-102,7"`` -> [100, 101, 102, 7]; ValueError on anything else."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        if sep:
            a, b = int(lo), int(hi)
            if b < a:
                raise ValueError(f"seed range {part!r} runs backwards")
            seeds += range(a, b + 1)
        else:
            seeds.append(int(lo))
    return seeds


def parse_maps(text: str) -> list[str]:
    """``paper``, names, ``generated:N``, ``generated:A-B``, ``ros:`` regions -> map names (checked to load).

    A ``ros:PATH@X0,Y0,X1,Y1`` item keeps its crop's commas (``envs.maps.region.split_maps``).
    """
    from envs.maps.region import split_maps
    from envs.maps.resolve import resolve_map

    maps: list[str] = []
    for part in split_maps(text):
        if part == "paper":
            maps += PAPER_MAPS
        elif part.startswith("generated:") and "-" in part:
            maps += [f"generated:{s}" for s in parse_seeds(part.split(":", 1)[1])]
        else:
            maps.append(part)
    for m in dict.fromkeys(maps):
        resolve_map(m)  # a name that does not load stops the run before any episode
    return maps


def episode_key(variant: str, map_name: str, seed: int, faults: str) -> str:
    """The identity of an episode in a run (what resuming matches on)."""
    return f"{variant}|{map_name}|{seed}|{faults}"


def run_one(job: tuple[str, str, int, str, float, Any, dict[str, Any], str, str]) -> dict[str, Any]:
    """One episode (in a worker process): its record."""
    from evaluation.episode import run_episode

    variant, map_name, seed, fault, seconds, options, env, version, cpu = job
    m = run_episode(map_name, seed, fault, options.sync, seconds, progress=False, policy_options=options,
                    env_options=env, start_jitter=START_JITTER, posture_jitter=POSTURE_JITTER)  # fmt: skip
    record = {k: v for k, v in asdict(m).items() if k != "trace"}
    record.update(variant=variant, outcome=outcome(m).value, commit=version, cpu=cpu)
    return record


def _finite(values: list[Any]) -> list[float]:
    return [float(v) for v in values if v is not None and math.isfinite(float(v))]


def summary_row(variant: str, faults: str, map_name: str, records: list[dict[str, Any]]) -> dict[str, Any]:
    """The summary of some episodes: success with its Wilson interval, causes, metric quantiles."""
    n = len(records)
    ok = sum(bool(r["success"]) for r in records)
    interval = wilson_interval(ok, n)
    causes: dict[str, int] = {}
    for r in records:
        causes[r["outcome"]] = causes.get(r["outcome"], 0) + 1
    delivered = [r for r in records if r["success"]]
    row: dict[str, Any] = {"variant": variant, "faults": faults, "map": map_name, "episodes": n,
                           "successes": ok, "rate": ok / n if n else math.nan, "wilson_low": interval.low,
                           "wilson_high": interval.high, "causes": causes}  # fmt: skip
    metrics = {
        "final_error": ("final_distance_m", "m", delivered),
        "final_yaw_error": ("final_yaw_rad", "rad", delivered),
        "min_clearance": ("min_clearance_m", "m", records),
        "track_error_max": ("track_error_max_m", "m", records),
        "time": ("time_s", "s", records),
        "rtf": ("real_time_factor", "", records),
    }
    for name, (key, unit, group) in metrics.items():
        values = _finite([r.get(key) for r in group])
        suffix = f"_{unit}" if unit else ""
        row[f"{name}_median{suffix}"] = quantile(values, 0.5)
        row[f"{name}_p90{suffix}"] = quantile(values, 0.9)
    return row


def summarise(records: list[dict[str, Any]], compare: list[str]) -> dict[str, Any]:
    """Summary rows per variant, fault set and map (then ``all``), and the paired comparison."""
    rows = []
    for variant in dict.fromkeys(r["variant"] for r in records):
        mine = [r for r in records if r["variant"] == variant]
        for faults in dict.fromkeys(r["faults"] for r in mine):
            group = [r for r in mine if r["faults"] == faults]
            maps = list(dict.fromkeys(r["map"] for r in group))
            rows += [summary_row(variant, faults, m, [r for r in group if r["map"] == m]) for m in maps]
            if len(maps) > 1:
                rows.append(summary_row(variant, faults, "all", group))
    paired = None
    if compare:
        by_key = {episode_key(r["variant"], r["map"], r["seed"], r["faults"]): r for r in records}
        pairs = [(r, by_key.get(episode_key(COMPARE, r["map"], r["seed"], r["faults"])))
                 for r in records if r["variant"] == BASE]  # fmt: skip
        pairs = [(a, b) for a, b in pairs if b is not None]
        if pairs:
            t = paired_table([bool(a["success"]) for a, _ in pairs], [bool(b["success"]) for _, b in pairs])
            paired = {"variant": " ".join(compare), "both_success": t.both_success,
                      "base_only": t.base_only, "variant_only": t.variant_only, "both_fail": t.both_fail,
                      "p_value": t.p_value}  # fmt: skip
    return {"rows": rows, "paired": paired}


def _load(path: Path | None, header: dict[str, Any]) -> list[dict[str, Any]]:
    """The records of an earlier run of the same configuration (resuming), else none."""
    if path is None or not path.exists():
        return []
    old = json.loads(path.read_text())
    for key in ("policy_overrides", "env_overrides", "compare", "protocol"):
        if old.get(key) != header[key]:
            raise SystemExit(
                f"{path}: its {key} {old.get(key)!r} differ from this run's {header[key]!r}; "
                "resume with the same options or write another file"
            )
    return list(old.get("episodes", []))


def _write(path: Path | None, header: dict[str, Any], records: list[dict[str, Any]]) -> None:
    """Writes the run so far (atomically: a stop mid-write leaves the previous file)."""
    if path is None:
        return
    payload = {**header, "episodes": records, "summary": summarise(records, header["compare"])}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(payload, indent=1, default=float))
    os.replace(tmp, path)


def _print(summary: dict[str, Any]) -> None:
    def pct(v: float) -> str:
        return f"{100 * v:.0f}"

    def cm(v: Any) -> Any:
        return "-" if v is None else 100 * v

    rows = []
    for r in summary["rows"]:
        causes = ", ".join(f"{k} {v}" for k, v in sorted(r["causes"].items()) if k != Outcome.DELIVERED.value)
        rows.append([r["variant"], r["faults"], r["map"], f"{r['successes']}/{r['episodes']}",
                     f"{pct(r['wilson_low'])}-{pct(r['wilson_high'])}", causes or "-",
                     cm(r["final_error_median_m"]), cm(r["final_error_p90_m"]),
                     cm(r["min_clearance_median_m"]), cm(r["min_clearance_p90_m"]),
                     cm(r["track_error_max_median_m"]), cm(r["track_error_max_p90_m"]),
                     r["time_median_s"] or "-", r["time_p90_s"] or "-", r["rtf_median"] or "-",
                     r["rtf_p90"] or "-"])  # fmt: skip
    header = ["variant", "faults", "map", "success", "95 % CI [%]", "failures", "final err med [cm]",
              "p90", "clear med [cm]", "p90", "track max med [cm]", "p90", "time med [s]", "p90",
              "RTF med", "p90"]  # fmt: skip
    print_table("Success rates (Wilson 95 % intervals; final error over delivered episodes)", header, rows)
    p = summary.get("paired")
    if p:
        print_table(f"Paired: base against {p['variant']} (exact McNemar)",
                    ["both delivered", "base only", "variant only", "neither", "p"],
                    [[p["both_success"], p["base_only"], p["variant_only"], p["both_fail"],
                      p["p_value"]]])  # fmt: skip


def main(argv: list[str] | None = None) -> None:  # long: a CLI read top to bottom
    """Command line entry point."""
    from envs.maps.region import ROS_FORMS

    p = parser(__doc__.splitlines()[0])
    p.add_argument(
        "--maps", default="paper",
        help=f"comma-separated: paper, names, generated:N, generated:A-B, {ROS_FORMS}",
    )  # fmt: skip
    p.add_argument("--seeds", default="100-102", help="reset seeds: 0-99 tuning, 100 and up report")
    p.add_argument("--faults", default="none,realistic", help="comma-separated named fault sets")
    p.add_argument("--compare", action="append", default=[], metavar="KEY=VALUE",
                   help="a second policy variant on the same episodes (ScriptedPolicyOptions "
                   "overrides)")  # fmt: skip
    p.add_argument("--jobs", type=int, default=min(2, len(os.sched_getaffinity(0))),
                   help="episodes at once, one process (and core) each (default 2)")  # fmt: skip
    p.add_argument("--backend", default=Backend.PROCESS.value, choices=[b.value for b in Backend],
                   help="local processes (default) or Ray (benchmarks.backends)")  # fmt: skip
    p.add_argument("--address", default=None,
                   help="a Ray cluster's address (with --backend ray; default: a local cluster)")  # fmt: skip
    p.add_argument("--max-seconds", type=float, default=300.0, help="simulated time limit [s]")
    add_policy_argument(p)
    add_env_argument(p)
    args = p.parse_args(argv)
    from baseline.errors import OptionsError
    from envs.errors import ConfigError
    from envs.fault_sets import FAULT_SETS

    base_options = policy_options(p, args)
    try:
        backend = BackendOptions(Backend(args.backend), args.jobs, args.address)
        compare_options = base_options.with_overrides(args.compare) if args.compare else None
        maps = parse_maps(args.maps)
        seeds = parse_seeds(args.seeds)
    except (OptionsError, ConfigError, ValueError) as exc:
        p.error(str(exc))
    env = env_options(p, args)
    faults = [f.strip() for f in args.faults.split(",") if f.strip()]
    for f in faults:
        if f not in FAULT_SETS:
            p.error(f"unknown fault set {f!r}; choices: {', '.join(sorted(FAULT_SETS))}")
    protocol = {
        "start_jitter": list(START_JITTER),
        "posture_jitter": POSTURE_JITTER,
        "max_seconds": args.max_seconds,
    }
    header = {"machine": machine_description(), "command": "python -m benchmarks.robustness " + " ".join(
        sys.argv[1:] if argv is None else argv), "commit": commit(), "protocol": protocol,
        "policy_overrides": args.policy, "env_overrides": env, "compare": args.compare}  # fmt: skip
    records = _load(args.json, header)
    have = {episode_key(r["variant"], r["map"], r["seed"], r["faults"]) for r in records}
    variants = [(BASE, base_options)] + ([(COMPARE, compare_options)] if compare_options else [])
    cpu = header["machine"]["cpu"]
    jobs = [(v, m, s, f, args.max_seconds, o, env, header["commit"], cpu)
            for f in faults for m in maps for s in seeds for v, o in variants
            if episode_key(v, m, s, f) not in have]  # fmt: skip
    print(f"{len(jobs)} episodes to run ({len(records)} already in {args.json})", flush=True)
    start = time.perf_counter()

    def done(record: dict[str, Any]) -> None:
        records.append(record)
        _write(args.json, header, records)
        print(f"  {record['variant']} {record['map']} seed {record['seed']} {record['faults']}: "
              f"{record['outcome']} at {record['time_s']:.1f} s ({record['wall_s']:.0f} s wall)",
              flush=True)  # fmt: skip

    run_jobs(run_one, jobs, backend, done)
    summary = summarise(records, args.compare)
    _print(summary)
    print(f"\nwall time of this run: {time.perf_counter() - start:.0f} s for {len(jobs)} episodes")
    if args.json is not None:
        _write(args.json, header, records)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
