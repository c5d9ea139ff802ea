"""What an evaluation writes: plots per episode, a summary table, JSON and CSV."""

from __future__ import annotations

import csv
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from evaluation.cli import print_table
from evaluation.episode import EpisodeMetrics


def plot_episode(m: EpisodeMetrics, out: Path, map_name: str) -> list[Path]:  # long: a figure, panel by panel
    """Draws the trajectories over the map, the sync error, and the clearance and tracking error.

    Returns:
        The PNG paths.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from envs.maps.region import map_stem
    from envs.maps.resolve import resolve_map

    spec = resolve_map(map_name)
    stem = f"{map_stem(str(m.map))}_s{m.seed}_{m.faults}_{m.sync.replace('+', '_')}"
    paths = []
    fig, ax = plt.subplots(figsize=(6, 6))
    grid = spec.occupancy_grid(0.025)
    x0, y0 = grid.origin
    ny, nx = grid.occupied.shape
    ax.imshow(grid.occupied, origin="lower", cmap="Greys", extent=(x0, x0 + nx * 0.025, y0, y0 + ny * 0.025))
    for key, style in (("table", "k-"), ("r1", "b-"), ("r2", "r-")):
        if m.trace.get(key):
            p = np.array(m.trace[key])
            ax.plot(p[:, 0], p[:, 1], style, lw=1, label=key)
    ax.plot(spec.goal.x, spec.goal.y, "g*", ms=14, label="goal")
    ax.set_title(
        f"{m.map} seed {m.seed} ({m.faults}): {'success' if m.success else m.termination or m.phase}"
    )
    ax.legend(loc="upper left", fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    paths.append(out / f"{stem}_map.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    if m.trace.get("sync"):
        t = np.array(m.trace["t"])
        s = np.array(m.trace["sync"])
        fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
        for j, (name, unit) in enumerate((("X", "mm"), ("Y", "mm"), ("yaw", "mrad"))):
            axes[j].plot(t, 1000 * s[:, j])
            axes[j].set_ylabel(f"{name} [{unit}]")
        axes[-1].set_xlabel("time [s]")
        axes[0].set_title(f"sync error (ground truth), {m.sync}")
        paths.append(out / f"{stem}_sync.png")
        fig.savefig(paths[-1], dpi=100)
        plt.close(fig)
    if m.trace.get("clearance"):
        fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        c = np.array(m.trace["clearance"])
        axes[0].plot(c[:, 0], 100 * c[:, 1], "k-", lw=1)
        axes[0].axhline(0.0, color="r", lw=0.8)
        axes[0].set_ylabel("clearance [cm]")
        axes[0].set_title("closest approach to obstacles and walls; table off its plan (ground truth)")
        if m.trace.get("track"):
            k = np.array(m.trace["track"])
            axes[1].plot(k[:, 0], 100 * k[:, 1], "k.", ms=2, label="true")
            axes[1].plot(k[:, 0], 100 * k[:, 2], "m.", ms=2, label="believed")
            axes[1].legend(loc="upper left", fontsize=8)
        axes[1].set_ylabel("off the plan [cm]")
        axes[1].set_xlabel("time [s]")
        paths.append(out / f"{stem}_margins.png")
        fig.savefig(paths[-1], dpi=100)
        plt.close(fig)
    return paths


def print_summary(rows: list[EpisodeMetrics]) -> None:
    """Prints the per-episode table and the success summary."""
    print_table(
        "Episodes (ground-truth metrics)",
        ["map", "seed", "faults", "sync", "success", "end", "time [s]", "path [m]", "v [m/s]",
         "sync X [mm]", "sync Y [mm]", "sync yaw [mrad]", "clear [cm]", "track [cm]", "believed [cm]",
         "RTF"],
        [
            [m.map, m.seed, m.faults, m.sync, m.success, m.termination or m.phase, m.time_s, m.path_length_m,
             m.mean_velocity, 1000 * m.sync_x_mean, 1000 * m.sync_y_mean, 1000 * m.sync_yaw_mean,
             100 * m.min_clearance_m, 100 * m.track_error_max_m, 100 * m.belief_track_error_max_m,
             m.real_time_factor]
            for m in rows
        ],
    )  # fmt: skip
    n = len(rows)
    ok = sum(m.success for m in rows)
    print(f"\nsuccess: {ok}/{n}")


def write_results(rows: list[EpisodeMetrics], out: Path, json_path: Path | None) -> None:
    """Writes the episodes as JSON and CSV."""
    out.mkdir(parents=True, exist_ok=True)
    records = []
    for m in rows:
        d = asdict(m)
        d.pop("trace")
        records.append(d)
    payload = {
        "episodes": records,
        "success_rate": float(np.mean([m.success for m in rows])) if rows else 0.0,
    }
    (out / "episodes.json").write_text(json.dumps(payload, indent=2, default=float))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(payload, indent=2, default=float))
    with (out / "episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(records[0]) if records else [])
        w.writeheader()
        w.writerows(records)
