"""Markdown tables of the benchmarks other than the success rates, for ``benchmarks.report``.

- ``benchmarks.stages --compare`` files: each stage's cost before and after, per simulated second,
  and the episode's wall time over its raw physics (``physics_ratio``).
- ``benchmarks.visual_feedback`` files: the paper's homography estimator and the PnP default on
  the same frames.
- ``benchmarks.residual`` files: the base and base + each trained residual on the same held-out
  seeds, pooled over the training runs, with the exact McNemar test.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

MISSING = "—"
"""The cell of a figure the results do not hold."""


def _fixed(value: Any, digits: int) -> str:
    return MISSING if value is None else f"{float(value):.{digits}f}"


def markdown_table(header: Sequence[str], align: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """The lines of a Markdown table, each cell's pipes escaped (``benchmarks.report``'s too)."""
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |"]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return lines


def is_stages_comparison(payload: Mapping[str, Any]) -> bool:
    """Whether ``payload`` is a ``benchmarks.stages --compare`` file."""
    return "compared" in payload and isinstance(payload.get("physics_ratio"), list)


def stages_table(payload: Mapping[str, Any]) -> list[str]:
    """Each stage's cost [ms per simulated second] before and after, and the physics ratio.

    Args:
        payload: a ``benchmarks.stages --compare`` file (``rows``, ``runs``, ``physics_ratio``).

    Returns:
        The table's lines, with a line naming the two runs.
    """
    runs = payload["runs"]
    names = [f"`{r.get('commit') or '?'}`" for r in runs]
    header = ["stage", f"{names[0]} [ms per sim s]", f"{names[1]} [ms per sim s]", "after / before"]
    rows = []
    for r in payload["rows"]:
        before, after = r["before"], r["after"]
        ratio = MISSING if not before else f"{after / before:.2f}"
        label = r["stage"].strip()
        depth = (len(r["stage"]) - len(r["stage"].lstrip())) // 2
        rows.append([("&nbsp;&nbsp;" * depth) + label, _fixed(before, 1), _fixed(after, 1), ratio])
    ratio = payload["physics_ratio"]
    rows.append(["**episode wall time / raw physics**", f"{ratio[0]:.2f}x", f"{ratio[1]:.2f}x",
                 f"{ratio[1] / ratio[0]:.2f}"])  # fmt: skip
    episodes = ", ".join(
        f"{n}: {_fixed(r.get('sim_s'), 1)} s simulated in {_fixed(r.get('wall_s'), 1)} s ({r.get('end')})"
        for n, r in zip(names, runs, strict=True)
    )
    return [f"Both runs on one core of the same machine, one after the other; {episodes}.", "",
            *markdown_table(header, ["---", "---:", "---:", "---:"], rows)]  # fmt: skip


def is_estimator_comparison(payload: Mapping[str, Any]) -> bool:
    """Whether ``payload`` is a ``benchmarks.visual_feedback`` file."""
    return "table2" in payload and "summary" in payload


def _walk_cells(walk: Mapping[str, Any] | None) -> list[str]:
    if not walk or walk.get("error_mean") is None:
        return [MISSING] * 4
    x, y, yaw = walk["error_mean"]
    return [_fixed(walk.get("valid_pct"), 0), _fixed(1e3 * x, 1), _fixed(1e3 * y, 1), _fixed(1e3 * yaw, 1)]


def estimator_table(payload: Mapping[str, Any], default: str) -> list[str]:
    """The visual feedback's estimators on the same frames: Table 2 rows and the walks' errors.

    Args:
        payload: a ``benchmarks.visual_feedback`` file.
        default: the estimator the pipeline runs (``VisualFeedbackOptions().estimator``).

    Returns:
        The table's lines.
    """
    header = ["estimator", "Table 2 rows below the paper's error", "mean ms per frame",
              "kinematic walk: valid [%]", "err x [mm]", "err y [mm]", "err yaw [mrad]",
              "pair walk: valid [%]", "err x [mm]", "err y [mm]", "err yaw [mrad]"]  # fmt: skip
    dynamic = (payload.get("table5_dynamic_walk") or {}).get("figures") or {}
    rows = []
    for name, s in payload["summary"].items():
        label = f"{name} (default)" if name == default else name
        kinematic = _walk_cells(payload["table5_kinematic_walk"].get(name))
        beats = f"{s['rows_beating_paper']}/{s['rows']}"
        pair_walk = _walk_cells(dynamic.get(name))
        rows.append([label, beats, _fixed(s.get("mean_time_ms"), 2), *kinematic, *pair_walk])
    return markdown_table(header, ["---", *["---:"] * (len(header) - 1)], rows)


def is_residual_comparison(payload: Mapping[str, Any]) -> bool:
    """Whether ``payload`` is a ``benchmarks.residual`` file."""
    return "base" in payload and "models" in payload and "seeds" in payload


def _p(test: Mapping[str, Any] | None) -> str:
    if not test:
        return MISSING
    p = float(test["p_value"])
    return f"{p:.3g}" if p >= 1e-3 else f"{p:.1e}"


def residual_table(payload: Mapping[str, Any]) -> list[str]:
    """The base and base + each residual: delivered with a Wilson interval, falls, sync, tilt, McNemar.

    Args:
        payload: a ``benchmarks.residual`` file (``base``, ``models``, optional ``pooled``).

    Returns:
        The table's lines, with a line naming the seeds.
    """
    header = ["policy", "delivered", "Wilson 95 %", "falls", "sync [mm]", "max tilt [deg]",
              "gain [points]", "exact McNemar p"]  # fmt: skip
    rows = []
    for s in [payload["base"], *payload["models"], *([payload["pooled"]] if payload.get("pooled") else [])]:
        low, high = s["wilson_95"]
        test = s.get("mcnemar")
        gain = MISSING if not test else f"{test['gain_points']:+.1f}"
        interval = f"{100 * low:.0f}-{100 * high:.0f} %"
        figures = [str(s["falls"]), _fixed(s["sync_mm"], 1), _fixed(s["max_tilt_deg"], 2), gain, _p(test)]
        rows.append([s["policy"], f"{s['delivered']}/{s['episodes']}", interval, *figures])
    first, last = payload["seeds"]
    return [f"Held-out seeds {first}-{last}, the same for every policy.", "",
            *markdown_table(header, ["---", *["---:"] * 7], rows)]  # fmt: skip
