"""Shared plumbing of the benchmark scripts: an argument parser, a table printer, JSON output."""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import subprocess
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from evaluation.cli import (  # noqa: F401  (the benchmarks import them from here)
    add_env_argument,
    add_policy_argument,
    env_options,
    policy_options,
    print_table,
)


def parser(description: str) -> argparse.ArgumentParser:
    """An argument parser with the ``--json PATH`` option every benchmark has."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--json", type=Path, default=None, help="write the figures to this JSON file")
    return p


def use_one_core(core: int | None = None) -> int:
    """Confines the calling process to one CPU core, its renderer and OpenCV included.

    The process is pinned to ``core`` (default: the first core it may run on); llvmpipe draws on
    the calling thread (``LP_NUM_THREADS=0``, read when the first GL context is made, so call this
    before making an env) and OpenCV runs single-threaded. A real-time factor measured so is the
    one of a single core, not of threads spread over the machine's idle cores.

    Args:
        core: CPU id (one of ``os.sched_getaffinity(0)``).

    Returns:
        The core used.
    """
    import cv2

    allowed = sorted(os.sched_getaffinity(0))
    core = allowed[0] if core is None else int(core)
    if core not in allowed:
        raise ValueError(f"core {core} is not one of this process's cores {allowed}")
    os.sched_setaffinity(0, {core})
    os.environ["LP_NUM_THREADS"] = "0"
    cv2.setNumThreads(1)
    return core


def _module_name() -> str:
    """The running benchmark's module (``benchmarks.stages``), from ``python -m``."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    return spec.name if spec is not None else Path(sys.argv[0]).stem


def _pin_worker(cores: Any) -> None:
    use_one_core(cores.get())


def process_pool(workers: int, one_core: bool = True) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes, each pinned to a core of its own when ``one_core``.

    The cores are dealt out in turn (:func:`use_one_core`), so use at most as many workers as the
    machine has idle cores.
    """
    if not one_core:
        return ProcessPoolExecutor(workers)
    cores = multiprocessing.Queue()
    allowed = sorted(os.sched_getaffinity(0))
    for k in range(workers):
        cores.put(allowed[k % len(allowed)])
    return ProcessPoolExecutor(workers, initializer=_pin_worker, initargs=(cores,))


def map_jobs(
    function: Callable[[Any], Any], jobs: Sequence[Any], workers: int = 1, one_core: bool = False
) -> list[Any]:
    """``function`` of every job, in order; ``workers`` > 1 runs them at once, one process each.

    Args:
        function: called with each job (picklable, at module level).
        jobs: the jobs.
        workers: processes at once (1: run here).
        one_core: each process on a core of its own (:func:`use_one_core`; the cores are dealt
            out in turn, so use at most as many workers as the machine has idle cores).
    """
    if workers > 1:
        with process_pool(workers, one_core) as pool:
            return list(pool.map(function, jobs))
    if one_core:
        use_one_core()
    return [function(j) for j in jobs]


#: The packages whose versions change the figures (a simulated episode is chaotic).
NUMERICAL_PACKAGES = ("mujoco", "numpy", "scipy", "opencv-python-headless", "pin", "proxsuite", "numba")


def machine_description() -> dict[str, Any]:
    """The machine and the numerical packages' versions, for the JSON records.

    Returns:
        ``python``, ``cpu`` (the model name from ``/proc/cpuinfo`` where there is one), ``cores``
        and ``packages`` (name -> version, ``None`` if not installed).
    """
    from importlib.metadata import PackageNotFoundError, version

    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            cpu = next((ln.split(":", 1)[1].strip() for ln in info if ln.startswith("model name")), cpu)
    except OSError:
        pass
    packages: dict[str, str | None] = {}
    for name in NUMERICAL_PACKAGES:
        try:
            packages[name] = version(name)
        except PackageNotFoundError:
            packages[name] = None
    return {"python": platform.python_version(), "cpu": cpu, "cores": os.cpu_count(), "packages": packages}


def commit() -> str:
    """The checkout's short commit, with ``+dirty`` when it has uncommitted changes."""
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                              text=True, check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def write_json(path: Path | None, figures: dict[str, Any]) -> None:
    """Writes the figures as JSON when a path is given, with the machine, the command and the commit."""
    if path is None:
        return
    command = " ".join(["python -m", _module_name(), *sys.argv[1:]])
    figures = {"machine": machine_description(), "command": command, "commit": commit(), **figures}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(figures, indent=2, default=float))
    print(f"\nwrote {path}")
