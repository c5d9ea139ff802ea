"""Where a sweep's jobs run: local processes, one core each, or a Ray cluster.

    python -m benchmarks.robustness ... --backend ray [--address ray://HEAD:10001] --jobs 8

A sweep hands :func:`run_jobs` a picklable module-level function and its jobs, and gets each
result back through ``done`` as soon as it ends, in whatever order the jobs finish (the sweeps
write every record as it arrives, so a stopped run keeps what it measured).

- ``process``: a pool of ``workers`` processes on this machine, each pinned to a core of its own
  (:func:`benchmarks.common.process_pool`).
- ``ray``: Ray tasks of one CPU each. Without ``address``, a local Ray cluster of ``workers`` CPUs
  is started for the sweep and stopped after it; with one, the tasks go to that cluster, whose
  nodes must have the project installed at the same commit (the records name the commit and
  each episode's CPU, and an episode is chaotic: other CPUs or versions give other bits).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

from baseline.errors import OptionsError

REPO_ROOT = Path(__file__).resolve().parents[1]
#: The environment variables a worker needs to render headless and import this checkout.
WORKER_ENV = ("MUJOCO_GL", "PYOPENGL_PLATFORM")


class Backend(StrEnum):
    """Where the jobs run."""

    PROCESS = "process"
    RAY = "ray"


@dataclass(frozen=True)
class BackendOptions:
    """How a sweep runs its jobs.

    Attributes:
        backend: local processes or Ray.
        workers: jobs at once (``process``: processes, one core each; ``ray`` without
            ``address``: the local cluster's CPUs).
        address: a Ray cluster's address (``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``); None:
            a local cluster for this sweep. Only with ``backend=ray``.
    """

    backend: Backend = Backend.PROCESS
    workers: int = 2
    address: str | None = None

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "backend", Backend(self.backend))
        except ValueError:
            choices = ", ".join(b.value for b in Backend)
            raise OptionsError(f"unknown backend {self.backend!r}; choices: {choices}") from None
        if self.workers < 1:
            raise OptionsError(f"workers must be >= 1, got {self.workers}")
        if self.address is not None and self.backend is not Backend.RAY:
            raise OptionsError("address names a Ray cluster: use it with backend=ray")


def run_jobs(
    function: Callable[[Any], Any], jobs: Sequence[Any], options: BackendOptions, done: Callable[[Any], None]
) -> None:
    """Runs ``function(job)`` for every job; ``done(result)`` as each ends.

    Args:
        function: a module-level (picklable) function of one job.
        jobs: the jobs (picklable).
        options: where they run.
        done: called in the calling process with each result, in the order they finish.
    """
    if not jobs:
        return
    if options.backend is Backend.RAY:
        _run_on_ray(function, jobs, options, done)
    else:
        _run_in_processes(function, jobs, options.workers, done)


def _run_in_processes(
    function: Callable[[Any], Any], jobs: Sequence[Any], workers: int, done: Callable[[Any], None]
) -> None:
    from benchmarks.common import process_pool, use_one_core

    if workers <= 1:
        use_one_core()
        for job in jobs:
            done(function(job))
        return
    with process_pool(workers) as pool:
        pending = {pool.submit(function, job) for job in jobs}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                done(f.result())


def _ray_job(function: Callable[[Any], Any], job: Any) -> Any:
    """One job in a Ray worker: single-threaded OpenCV and llvmpipe, as a pinned local worker."""
    import cv2

    os.environ["LP_NUM_THREADS"] = "0"
    cv2.setNumThreads(1)
    return function(job)


def _run_on_ray(
    function: Callable[[Any], Any], jobs: Sequence[Any], options: BackendOptions, done: Callable[[Any], None]
) -> None:
    try:
        import ray
    except ImportError as exc:
        raise OptionsError("backend=ray needs Ray: pip install 'nao-cotransport[rl]'") from exc
    env_vars = {k: os.environ[k] for k in WORKER_ENV if k in os.environ}
    paths = [str(REPO_ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
    env_vars["PYTHONPATH"] = os.pathsep.join(paths)  # this checkout, not another install
    local = options.address is None
    ray.init(
        address=options.address,
        num_cpus=options.workers if local else None,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": env_vars},
    )
    try:
        task = ray.remote(num_cpus=1)(_ray_job)
        pending = [task.remote(function, job) for job in jobs]
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            for ref in finished:
                done(ray.get(ref))
    finally:
        ray.shutdown()
