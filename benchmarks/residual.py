"""Residual agents against their base on the walking task: paired episodes on held-out seeds.

    python -m benchmarks.residual --model RUN_A/model.zip [--model RUN_B/model.zip ...]
        [--episodes 200] [--first-seed 1000000] [--jobs 2] [--backend process|ray] [--json PATH]
    python -m benchmarks.residual --tuning [--episodes 40] [--json PATH]

Each ``--model`` is one training run's residual (``agents.train``; its ``config.yaml`` beside it
gives the view and the task; the checkpoint rule is the run's last model, ``OUT/model.zip``). The
base alone (a zero residual) and base + each residual run the same ``--episodes`` seeds, from
``--first-seed`` on, all held out (``agents.residual.HELD_OUT_SEEDS``, disjoint from every training
episode's seed; asserted). Per policy: episodes delivered with a 95 % Wilson interval, falls,
mean sync error, table tilt and effort; per residual, the exact McNemar test on the paired
outcomes against the base. Pooled: the residuals' episodes together, each paired with the base's
episode of its seed. Without ``--model`` it evaluates the base alone (the default task).

``--jobs N`` splits the seeds into N chunks per policy, run by local processes (one core each) or,
with ``--backend ray``, by Ray tasks (``benchmarks.backends``); the figures do not depend on it.

``--tuning`` runs the base alone on the tuning seeds (``agents.residual.TUNING_SEEDS``, disjoint
from the held-out and the training seeds): the check that fixed the task's fault ranges
(``agents.walking_task.SLIP`` and ``PUSH``) before any training, aiming at 40-80 % delivered.

The first residual sketch (all joints, ``--base hold|scripted``) is ``python -m agents.compare``.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from dataclasses import asdict  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from agents.evaluate import EpisodeResult, Outcome, TrainedResidual, check_held_out, evaluate  # noqa: E402
from agents.residual import HELD_OUT_SEEDS, TUNING_SEEDS  # noqa: E402
from agents.train_config import View  # noqa: E402
from agents.walking_task import WalkingTaskOptions  # noqa: E402
from baseline.errors import OptionsError  # noqa: E402
from benchmarks.backends import Backend, BackendOptions, run_jobs  # noqa: E402
from benchmarks.common import parser, print_table, write_json  # noqa: E402
from benchmarks.stats import paired_table, wilson_interval  # noqa: E402
from envs.errors import ConfigError  # noqa: E402


def summary(label: str, episodes: list[EpisodeResult]) -> dict[str, Any]:
    """One policy's figures: delivered (Wilson 95 %), falls, sync, tilt, effort."""
    n = len(episodes)
    delivered = sum(e.delivered for e in episodes)
    interval = wilson_interval(delivered, n)
    return {
        "policy": label,
        "episodes": n,
        "delivered": delivered,
        "success": delivered / n,
        "wilson_95": [interval.low, interval.high],
        "falls": sum(e.outcome is Outcome.FALL for e in episodes),
        "sync_mm": float(np.mean([e.sync_mm for e in episodes])),
        "max_tilt_deg": float(np.mean([e.max_tilt_deg for e in episodes])),
        "effort": float(np.mean([e.effort for e in episodes])),
    }


def paired(base: list[EpisodeResult], variant: list[EpisodeResult]) -> dict[str, Any]:
    """The exact McNemar test of ``variant`` against ``base`` on the same seeds."""
    if [e.seed for e in base] != [e.seed for e in variant]:
        raise ConfigError("paired episodes must run the same seeds in the same order")
    table = paired_table([e.delivered for e in base], [e.delivered for e in variant])
    return {**asdict(table), "gain_points": 100.0 * (table.variant_only - table.base_only) / len(base)}


def _row(s: dict[str, Any], test: dict[str, Any] | None) -> list[Any]:
    low, high = s["wilson_95"]
    p = "" if test is None else f"{test['p_value']:.3g}"
    delivered, interval = f"{s['delivered']}/{s['episodes']}", f"{100 * low:.0f}-{100 * high:.0f} %"
    return [s["policy"], delivered, interval, s["falls"], s["sync_mm"], s["max_tilt_deg"], s["effort"], p]


def _evaluate_chunk(job: tuple[int, Path | None, View, WalkingTaskOptions, list[int], bool]) -> tuple:
    """One worker's share: ``(policy index, results)`` of a policy (None: the base) on some seeds."""
    index, model, view, task, seeds, tuning = job
    policy = None if model is None else TrainedResidual(model)
    return index, evaluate(view if policy is None else policy.config.view, task, seeds, policy, tuning)


def _run_all(jobs: list[tuple], backend: BackendOptions, n_policies: int) -> list[list[EpisodeResult]]:
    """Each policy's episodes, in seed order, from the chunks run by ``backend``."""
    got: list[list[EpisodeResult]] = [[] for _ in range(n_policies)]

    def done(result: tuple) -> None:
        got[result[0]] += result[1]

    run_jobs(_evaluate_chunk, jobs, backend, done)
    return [sorted(g, key=lambda e: e.seed) for g in got]


def compare(
    models: list[Path], seeds: list[int], tuning: bool = False, backend: BackendOptions | None = None
) -> dict[str, Any]:
    """The base and each model on ``seeds``; per model and pooled figures.

    Args:
        models: trained residuals.
        seeds: held-out seeds (``tuning``: tuning seeds, the base alone).
        tuning: the base alone on tuning seeds.
        backend: where the episodes run (default: here, one process); the seeds are split into
            one chunk per worker and policy.
    """
    backend = backend or BackendOptions(workers=1)
    if tuning:
        if models or not all(s in TUNING_SEEDS for s in seeds):
            raise ConfigError(f"--tuning runs the base alone on tuning seeds in [{TUNING_SEEDS.start}, "
                              f"{TUNING_SEEDS.stop}), no --model")  # fmt: skip
    else:
        check_held_out(seeds)
    # Only the configs here: a model loaded (torch used) before the workers fork deadlocks them.
    configs = [TrainedResidual.config_of(m) for m in models]
    tasks = {c.task for c in configs} or {WalkingTaskOptions()}
    if len(tasks) > 1:
        raise ConfigError("the models were trained on different tasks; compare them on one task at a time")
    task = tasks.pop()
    view = configs[0].view if configs else View.PER_ROBOT
    chunks = [seeds[k :: backend.workers] for k in range(backend.workers) if seeds[k :: backend.workers]]
    every = enumerate([None, *models])
    jobs = [(i, model, view, task, chunk, tuning) for i, model in every for chunk in chunks]
    base, *runs = _run_all(jobs, backend, 1 + len(models))
    figures: dict[str, Any] = {"seeds": [seeds[0], seeds[-1]], "base": summary("base", base), "models": []}
    figures["episodes"] = {"base": [_episode(e) for e in base]}
    for model, run in zip(models, runs, strict=True):
        figures["models"].append({**summary(f"base + {model}", run), "mcnemar": paired(base, run)})
        figures["episodes"][str(model)] = [_episode(e) for e in run]
    if len(runs) > 1:
        pooled = [e for run in runs for e in run]
        figures["pooled"] = {**summary(f"base + residual, {len(runs)} runs pooled", pooled),
                             "mcnemar": paired(base * len(runs), pooled)}  # fmt: skip
    return figures


def _episode(e: EpisodeResult) -> dict[str, Any]:
    return {**asdict(e), "outcome": e.outcome.value}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Command line entry point; returns the figures it prints."""
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--model", type=Path, action="append", default=[], help="a trained residual (repeatable)")
    p.add_argument("--episodes", type=int, default=200, help="held-out seeds, each run by every policy")
    p.add_argument(
        "--first-seed", type=int, default=None, help="default: the first held-out (or tuning) seed"
    )
    p.add_argument("--tuning", action="store_true", help="the base alone on the tuning seeds")
    p.add_argument("--jobs", type=int, default=1, help="workers, one core each (default 1: here)")
    p.add_argument("--backend", default=Backend.PROCESS.value, choices=[b.value for b in Backend],
                   help="local processes (default) or Ray (benchmarks.backends)")  # fmt: skip
    p.add_argument("--address", default=None, help="a Ray cluster's address (with --backend ray)")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be >= 1")
    first = args.first_seed
    if first is None:
        first = TUNING_SEEDS.start if args.tuning else HELD_OUT_SEEDS.start
    seeds = list(range(first, first + args.episodes))
    try:
        backend = BackendOptions(Backend(args.backend), args.jobs, args.address)
        figures = compare(args.model, seeds, args.tuning, backend)
    except (ConfigError, OptionsError) as exc:
        p.error(str(exc))
    rows = [_row(figures["base"], None)] + [_row(m, m["mcnemar"]) for m in figures["models"]]
    if "pooled" in figures:
        rows.append(_row(figures["pooled"], figures["pooled"]["mcnemar"]))
    print_table(
        f"Walking task, {'tuning' if args.tuning else 'held-out'} seeds {seeds[0]}-{seeds[-1]}: base against "
        "base + residual",
        ["policy", "delivered", "Wilson 95 %", "falls", "sync [mm]", "max tilt [deg]", "effort [(N m)^2]",
         "McNemar p"],
        rows,
    )  # fmt: skip
    write_json(args.json, figures)
    return figures


if __name__ == "__main__":
    main()
