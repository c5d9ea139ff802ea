"""Where a pipeline episode's wall-clock time goes: the stages of the env and the scripted policy.

    python -m benchmarks.stages [--json PATH] [--map paper_1] [--max-seconds 300]
        [--policy KEY=VALUE ...] [--env KEY=VALUE ...]
    python -m benchmarks.stages --compare BEFORE.json AFTER.json [--json PATH]

Runs one ``evaluation.episode.run_episode`` (the scripted pipeline, cameras on, reset seed 0) on one
core (``benchmarks.common.use_one_core``) with a wall-clock timer around each stage's method, and
prints per stage: its calls, its wall-clock seconds, its share of the episode, its cost per
simulated second, and the real-time factor the episode would have were that stage free. Nested
stages (indented) are parts of the stage above them, timed only while it runs; "other" rows are
the parent's time outside its timed parts. The timers add two ``perf_counter`` calls per call
(about 0.2 us each, a few hundred thousand calls an episode), so the real-time factor is that of
``benchmarks.pipeline`` to within noise. The last lines say what the 3x real-time goal of issue 7
leaves per simulated second.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from benchmarks.common import (
    add_env_argument,
    add_policy_argument,
    env_options,
    parser,
    policy_options,
    print_table,
    use_one_core,
    write_json,
)

# (label, parent label or "", "module:Class.method" or "module.function")
STAGES: tuple[tuple[str, str, str], ...] = (
    ("env step", "", "envs.cotransport_v1:CotransportEnv.step"),
    ("physics (mj_step)", "env step", "mujoco:mj_step"),
    ("head cameras (render + read)", "env step", "envs.cotransport_v1:CotransportEnv._capture_all"),
    ("policy act", "", "baseline.policy:ScriptedPolicy.act"),
    ("perception", "policy act", "baseline.policy:ScriptedPolicy._perceive"),
    ("visual odometry", "perception", "baseline.perception.visual_odometry:VisualOdometry.update"),
    ("visual feedback", "perception", "baseline.sync.visual_feedback:VisualFeedback.update"),
    ("occupancy mapping", "perception", "baseline.perception.mapping:OccupancyMapper.update"),
    ("fusion", "perception", "baseline.perception.fusion:OdometryFusion.update"),
    ("planning", "policy act", "baseline.policy:ScriptedPolicy._plan_or_replan"),
    ("fresh plans", "planning", "baseline.policy:ScriptedPolicy._plan_fresh"),
    ("deformations (Sec. 5.2)", "planning", "baseline.policy:ScriptedPolicy._deform"),
    ("synchronisation", "policy act", "baseline.policy:ScriptedPolicy._synchronise"),
    ("walking control", "policy act", "baseline.locomotion.walking:WalkingController.step"),
    ("whole-body QP", "walking control", "baseline.control.wbc:WholeBodyController.step"),
    ("state estimation", "walking control", "baseline.locomotion.estimation:BaseEstimator.update"),
    ("ZMP preview", "walking control", "baseline.locomotion.preview:ZmpPreviewController.step"),
)


@dataclass
class StageClock:
    """Wall-clock seconds and calls per stage label (filled by :func:`timed_stages`).

    A stage's calls are counted only inside its parent stage's (a capture at the reset is set-up,
    not part of an env step), so a parent's parts never add up to more than the parent.
    """

    seconds: dict[str, float] = field(default_factory=dict)
    calls: dict[str, int] = field(default_factory=dict)
    active: dict[str, int] = field(default_factory=dict)  # calls of the stage under way


def _resolve(target: str) -> tuple[Any, str]:
    """The object holding ``target``'s function and the attribute's name."""
    module_name, _, path = target.partition(":")
    owner: Any = importlib.import_module(module_name)
    *parents, name = path.split(".")
    for p in parents:
        owner = getattr(owner, p)
    if not callable(getattr(owner, name, None)):
        raise AttributeError(f"{target}: no such function")
    return owner, name


def _timer(function: Callable, label: str, parent: str, clock: StageClock) -> Callable:
    """``function`` timed as ``label``; counted only while ``parent`` runs (always when "")."""
    clock.seconds.setdefault(label, 0.0)
    clock.calls.setdefault(label, 0)
    seconds, calls, active, now = clock.seconds, clock.calls, clock.active, time.perf_counter
    active.setdefault(label, 0)

    def timed(*args, **kwargs):
        if parent and not active.get(parent):  # e.g. the reset's capture: outside the env step
            return function(*args, **kwargs)
        active[label] += 1
        t0 = now()
        try:
            return function(*args, **kwargs)
        finally:
            seconds[label] += now() - t0
            calls[label] += 1
            active[label] -= 1

    return timed


@contextmanager
def timed_stages(stages: tuple[tuple[str, str, str], ...] = STAGES) -> Iterator[StageClock]:
    """Wraps every stage's function with a wall-clock timer while the block runs; restores them after.

    Args:
        stages: ``(label, parent, "module:Class.method")`` per stage.

    Yields:
        The clock the timers fill.
    """
    clock = StageClock()
    patched: list[tuple[Any, str, Any]] = []  # (owner, name, its own attribute or None: inherited)
    try:
        for label, parent, target in stages:
            owner, name = _resolve(target)
            patched.append((owner, name, vars(owner).get(name)))
            setattr(owner, name, _timer(getattr(owner, name), label, parent, clock))
        yield clock
    finally:
        for owner, name, original in reversed(patched):
            if original is None:
                delattr(owner, name)
            else:
                setattr(owner, name, original)


def stage_rows(
    clock: StageClock, wall_s: float, sim_s: float, stages: tuple[tuple[str, str, str], ...] = STAGES
) -> list[dict[str, Any]]:
    """The table's rows: every stage, an "other" row per parent, and the episode's set-up.

    Args:
        clock: the filled clock.
        wall_s: the episode's wall-clock time [s].
        sim_s: the episode's simulated time [s].
        stages: the stages timed.

    Returns:
        Rows with ``stage`` (indented by depth), ``calls``, ``wall_s``, ``share_pct``,
        ``ms_per_sim_s`` and ``rtf_without`` (simulated over wall-clock seconds without the stage).
    """
    parent_of = {label: parent for label, parent, _ in stages}
    children: dict[str, list[str]] = {}
    for label, parent, _ in stages:
        children.setdefault(parent, []).append(label)

    def depth(label: str) -> int:
        return 0 if not parent_of.get(label) else 1 + depth(parent_of[label])

    def row(name: str, level: int, seconds: float, calls: int | str) -> dict[str, Any]:
        rest = wall_s - seconds
        return {
            "stage": "  " * level + name,
            "calls": calls,
            "wall_s": seconds,
            "share_pct": 100.0 * seconds / wall_s,
            "ms_per_sim_s": 1000.0 * seconds / sim_s,
            "rtf_without": sim_s / rest if rest > 0 else float("inf"),
        }

    rows: list[dict[str, Any]] = []

    def visit(label: str) -> None:
        level = depth(label)
        rows.append(row(label, level, clock.seconds[label], clock.calls[label]))
        kids = children.get(label, [])
        for k in kids:
            visit(k)
        if kids:
            other = clock.seconds[label] - sum(clock.seconds[k] for k in kids)
            rows.append(row("other", level + 1, other, "-"))

    for label in children[""]:
        visit(label)
    outside = wall_s - sum(clock.seconds[k] for k in children[""])
    rows.append(row("set-up, reset and metrics", 0, outside, "-"))
    return rows


def run(
    map_name: str, max_seconds: float, options: Any = None, env: dict[str, Any] | None = None
) -> dict[str, Any]:
    """One timed episode of the scripted pipeline.

    Args:
        map_name: a map for ``cotransport_v1``.
        max_seconds: simulated time limit [s].
        options: ``ScriptedPolicyOptions`` (None: the defaults).
        env: further ``cotransport_v1`` options (``run_episode``'s ``env_options``).

    Returns:
        ``rows`` (:func:`stage_rows`), ``wall_s``, ``sim_s``, ``real_time_factor``,
        ``physics_s`` (the wall time inside ``mj_step``), ``physics_ratio`` (the episode's wall time
        over it: a cost that depends much less on the CPU than the real-time factor), ``success``
        and ``end`` (the episode's end cause or phase).
    """
    from evaluation.episode import run_episode

    with timed_stages() as clock:
        t0 = time.perf_counter()
        m = run_episode(map_name, 0, "none", "reflection+visual", max_seconds, progress=False,
                        policy_options=options, env_options=env)  # fmt: skip
        wall = time.perf_counter() - t0
    rows = stage_rows(clock, wall, m.time_s)
    physics = next(r["wall_s"] for r in rows if r["stage"].strip() == "physics (mj_step)")
    return {
        "rows": rows,
        "wall_s": wall,
        "sim_s": m.time_s,
        "real_time_factor": m.time_s / wall,
        "physics_s": physics,
        "physics_ratio": wall / physics if physics > 0 else float("nan"),
        "success": m.success,
        "end": m.termination or m.phase,
    }


def compare_runs(before: dict[str, Any], after: dict[str, Any]) -> dict[str, Any]:
    """Two runs' stages side by side: ms per simulated second before and after, and their ratio.

    Args:
        before: a ``--json`` payload of this benchmark (the earlier commit).
        after: another one, measured on the same machine.

    Returns:
        ``rows`` (stage, before, after [ms per sim s]), ``physics_ratio`` (before, after) and
        each run's ``commit``, ``wall_s``, ``sim_s`` and ``end``.

    Raises:
        ValueError: a payload without stage rows, or two runs of different stages.
    """
    for name, run in (("before", before), ("after", after)):
        if not isinstance(run.get("rows"), list):
            raise ValueError(f"the {name} run has no stage rows (a benchmarks.stages --json file?)")
    if [r["stage"] for r in before["rows"]] != [r["stage"] for r in after["rows"]]:
        raise ValueError("the two runs time different stages (benchmarks.stages.STAGES changed)")
    rows = [{"stage": b["stage"], "before": b["ms_per_sim_s"], "after": a["ms_per_sim_s"]}
            for b, a in zip(before["rows"], after["rows"], strict=True)]  # fmt: skip
    keys = ("commit", "wall_s", "sim_s", "end", "physics_ratio")
    return {"rows": rows, "physics_ratio": [before["physics_ratio"], after["physics_ratio"]],
            "runs": [{k: run.get(k) for k in keys} for run in (before, after)]}  # fmt: skip


def _compare_main(p: Any, paths: list[str], out: Any) -> None:
    import json
    from pathlib import Path

    try:
        runs = [json.loads(Path(x).read_text()) for x in paths]
        result = compare_runs(*runs)
    except (OSError, ValueError) as exc:
        p.error(f"--compare: {exc}")
    commits = [r["commit"] or "?" for r in result["runs"]]
    print_table(
        f"Stages, ms per simulated second: {commits[0]} against {commits[1]}",
        ["stage", commits[0], commits[1]],
        [[r["stage"], r["before"], r["after"]] for r in result["rows"]]
        + [["physics ratio [x]", *result["physics_ratio"]]],
    )
    write_json(out, {**result, "compared": paths})


def main() -> None:  # long: a CLI read top to bottom
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--map", default="paper_1")
    p.add_argument("--max-seconds", type=float, default=300.0)
    p.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"), default=None,
                   help="no episode: two --json runs side by side (written with --json)")  # fmt: skip
    add_policy_argument(p)
    add_env_argument(p)
    args = p.parse_args()
    if args.compare:
        _compare_main(p, args.compare, args.json)
        return
    options = policy_options(p, args)
    env_values = env_options(p, args)
    core = use_one_core()
    result = run(args.map, args.max_seconds, options, env_values)
    keys = ["stage", "calls", "wall_s", "share_pct", "ms_per_sim_s", "rtf_without"]
    print_table(
        f"Stages of a scripted pipeline episode on {args.map} (seed 0, cameras on, one core: cpu {core})",
        ["stage", "calls", "wall [s]", "share [%]", "ms per sim s", "RTF without it"],
        [[r[k] for k in keys] for r in result["rows"]],
    )
    budget = 1000.0 / 3.0
    env = next(r for r in result["rows"] if r["stage"] == "env step")["ms_per_sim_s"]
    walking = next(r for r in result["rows"] if r["stage"] == "  walking control")["ms_per_sim_s"]
    end = "delivered" if result["success"] else result["end"]
    print(f"\n{result['sim_s']:.4g} s simulated in {result['wall_s']:.4g} s: real-time factor "
          f"{result['real_time_factor']:.3g} ({end})")  # fmt: skip
    print(f"episode wall time / raw physics (mj_step) wall time: {result['physics_ratio']:.2f}x "
          "(bar 8x, goal 6x)")  # fmt: skip
    print(f"3x real time allows {budget:.0f} ms per simulated second; the env step takes {env:.0f}, "
          f"the walking control {walking:.0f}")  # fmt: skip
    if args.policy or args.env:
        given = [f"--policy {v}" for v in args.policy] + [f"--env {v}" for v in args.env]
        print(f"overrides: {' '.join(given)}")
    write_json(args.json, {**result, "map": args.map, "policy_overrides": args.policy,
                           "env_overrides": env_values, "core": core})  # fmt: skip


if __name__ == "__main__":
    main()
