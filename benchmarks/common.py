"""Shared plumbing of the benchmark scripts: an argument parser, a table printer, JSON output."""

from __future__ import annotations

import argparse
import json
import platform
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any


def parser(description: str) -> argparse.ArgumentParser:
    """An argument parser with the ``--json PATH`` option every benchmark has."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--json", type=Path, default=None, help="write the figures to this JSON file")
    return p


def map_jobs(function: Callable[[Any], Any], jobs: Sequence[Any], workers: int = 1) -> list[Any]:
    """``function`` of every job, in order; ``workers`` > 1 runs them at once, one process each."""
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            return list(pool.map(function, jobs))
    return [function(j) for j in jobs]


def print_table(title: str, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """Prints a fixed-width table to stdout.

    Args:
        title: a line printed above the table.
        header: column names.
        rows: table rows (numbers are formatted with 4 significant digits).
    """

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    text = [[cell(v) for v in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in text)) for i, h in enumerate(header)]
    print(f"\n{title}")
    print("  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)))
    print("  ".join("-" * w for w in widths))
    for r in text:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)))


def write_json(path: Path | None, figures: dict[str, Any]) -> None:
    """Writes the figures (plus the machine's description) as JSON when a path is given."""
    if path is None:
        return
    figures = {"machine": {"python": platform.python_version(), "cpu": platform.processor()}, **figures}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(figures, indent=2, default=float))
    print(f"\nwrote {path}")
