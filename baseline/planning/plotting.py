"""Pictures of plans over the costmap, in the spirit of the paper's Fig. 13."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from baseline.planning.costmap import Costmap
from baseline.planning.footprint import FootprintOptions, footprint_rectangles, rectangle_corners
from baseline.planning.trajectory import Trajectory


def plot_plan(
    costmap: Costmap,
    trajectory: Trajectory,
    path: str | Path,
    footprint: FootprintOptions | None = None,
    title: str = "",
    every: int = 1,
) -> Path:
    """Write a PNG of a plan's footprints over the costmap.

    Obstacles are yellow, the inflation zone red (darker is costlier), robot 1 red, robot 2 blue,
    the table orange; robot 1's pelvis path is a black line, the goal footprint is drawn thicker.

    Args:
        costmap: the costmap.
        trajectory: the planned trajectory.
        path: output file.
        footprint: system dimensions.
        title: figure title.
        every: draw the footprint at every ``every``-th lattice state.

    Returns:
        The written path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    footprint = footprint if footprint is not None else FootprintOptions()
    x0, x1, y0, y1 = costmap.extent
    img = np.ones(costmap.shape + (3,))
    cost = costmap.cost
    infl = np.isfinite(cost) & (cost > 1.0)
    shade = np.clip((cost[infl] - 1.0) / 98.0, 0.0, 1.0)
    img[infl] = np.stack([np.ones_like(shade), 0.85 - 0.6 * shade, 0.85 - 0.6 * shade], axis=-1)
    img[costmap.lethal] = (0.95, 0.85, 0.1)
    fig, ax = plt.subplots(figsize=(7, 7 * (y1 - y0) / max(x1 - x0, 1e-9) + 0.5))
    ax.imshow(img, origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest")
    wp = trajectory.waypoint_indices
    picks = list(wp[:: max(every, 1)])
    if picks[-1] != wp[-1]:
        picks.append(wp[-1])
    colours = ("tab:red", "tab:orange", "tab:blue")
    for n, i in enumerate(picks):
        last = n == len(picks) - 1 or n == 0
        corners = rectangle_corners(footprint_rectangles(trajectory.configs[i], footprint))
        for part, poly in enumerate(corners):
            ax.add_patch(
                Polygon(
                    poly,
                    closed=True,
                    fill=False,
                    edgecolor=colours[part],
                    linewidth=2.0 if last else 0.6,
                    alpha=1.0 if last else 0.7,
                )
            )
    ax.plot(trajectory.robot1[:, 0], trajectory.robot1[:, 1], "k-", linewidth=1.0)
    ax.plot(trajectory.robot2[:, 0], trajectory.robot2[:, 1], "k--", linewidth=0.8)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
