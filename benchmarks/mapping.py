"""Occupancy mapping (Sec. 3.1) in simulation: precision and recall of the fused grid.

The pair walks the scripted kinematic path of ``benchmarks.odometry`` through a room with box and
cylinder obstacles; then the walking controller's (full-dynamics) pair walk on ``cotransport_v1``
is replayed in the same room (its configurations and leg odometry recorded at 15 Hz). Each robot's visual
odometry and fusion run every frame; every third frame both depth images are added to the grids
at the robots' *fused* poses (and, for comparison, at their ground-truth poses), with the two
robots and the table excluded by footprints placed from the fused poses. One mapper per robot;
the planner's grid is their fusion.

The depth is what the env's head cameras read (``envs.depth_model.observed_depth``: the env's
default range, with ``--depth-noise`` and ``--edge-dropout`` its realistic noise, seeded), and
the grids are built with the mapper's own defaults, in log-odds mode, and with the pipeline's
options (``baseline.policy.default_stage_options("mapping")``).

Precision: occupied cells within one cell of a ground-truth obstacle (walls included) over all
occupied cells (strict: on a ground-truth cell). Recall: ground-truth obstacle cells (walls
excluded, they are mostly out of view) within one cell of an occupied cell; "detected" counts the
obstacles with at least one such cell.

    python -m benchmarks.mapping --json runs/mapping.json
    python -m benchmarks.mapping --depth-noise 0.0015 --edge-dropout 0.5   # the realistic set
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any, NamedTuple

import mujoco
import numpy as np

from baseline.perception.fusion import OdometryFusion
from baseline.perception.mapping import (
    MappingOptions,
    OccupancyGrid,
    OccupancyMapper,
    footprint_pixel_mask,
    fuse_grids,
    pair_footprints,
)
from baseline.perception.transforms import (
    invert,
    make_transform,
    pose2d_from_transform,
    transform_from_pose2d,
)
from baseline.perception.visual_odometry import VisualOdometry
from benchmarks.common import parser, print_table, write_json
from benchmarks.odometry import (
    ARC_LENGTH,
    CAMERAS,
    SPEED,
    STRAIGHT,
    EncoderDrift,
    Walk,
    build_walk,
    nominal_chest,
)
from benchmarks.visual_feedback import FPS, body_pose, record_pair_walk
from envs.config import CotransportOptions
from envs.depth_model import observed_depth
from envs.scene_options import Box, Cylinder

OBSTACLES = (
    Box(x=2.7, y=-0.6, size_x=0.3, size_y=0.3, height=0.25),
    Box(x=1.2, y=-1.0, size_x=0.4, size_y=0.2, height=0.2, yaw=0.4),
    Cylinder(x=3.0, y=1.0, radius=0.12, height=0.3),
    Cylinder(x=-1.0, y=0.7, radius=0.1, height=0.3),
    Box(x=-0.9, y=-0.8, size_x=0.3, size_y=0.3, height=0.2),
    Cylinder(x=1.8, y=1.1, radius=0.15, height=0.25),
)
RESOLUTION = 0.05
ORIGIN = (-1.6, -1.6)
SHAPE = (64, 104)


def truth_grid(model: Any, data: Any, geoms: np.ndarray) -> np.ndarray:
    """Cells whose centre lies inside one of the geoms' footprints (boxes and cylinders)."""
    ny, nx = SHAPE
    xs = ORIGIN[0] + (np.arange(nx) + 0.5) * RESOLUTION
    ys = ORIGIN[1] + (np.arange(ny) + 0.5) * RESOLUTION
    gx, gy = np.meshgrid(xs, ys)
    out = np.zeros(SHAPE, dtype=bool)
    for g in geoms:
        pos = data.geom_xpos[g]
        R = data.geom_xmat[g].reshape(3, 3)
        size = model.geom_size[g]
        dx, dy = gx - pos[0], gy - pos[1]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:
            out |= dx**2 + dy**2 <= size[0] ** 2
        else:
            u = R[0, 0] * dx + R[1, 0] * dy
            v = R[0, 1] * dx + R[1, 1] * dy
            out |= (np.abs(u) <= size[0]) & (np.abs(v) <= size[1])
    return out


def dilate(mask: np.ndarray) -> np.ndarray:
    """Dilation by one cell (8-neighbourhood)."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    tmp = out.copy()
    out[:, 1:] |= tmp[:, :-1]
    out[:, :-1] |= tmp[:, 1:]
    return out


def score(grid: OccupancyGrid, truth_all: np.ndarray, obstacles: list[np.ndarray]) -> dict:
    occ = grid.occupied
    n_occ = int(occ.sum())
    near_truth = dilate(truth_all)
    near_occ = dilate(occ)
    truth_obs = np.logical_or.reduce(obstacles)
    return {
        "occupied_cells": n_occ,
        "precision": float((occ & near_truth).sum() / n_occ) if n_occ else float("nan"),
        "precision_strict": float((occ & truth_all).sum() / n_occ) if n_occ else float("nan"),
        "recall": float((truth_obs & near_occ).sum() / truth_obs.sum()),
        "detected": int(sum(bool((o & near_occ).any()) for o in obstacles)),
        "obstacles": len(obstacles),
        "known_cells": int(grid.known.sum()),
    }


def kinematic_steps(walk: Walk, frames: int, rng: np.random.Generator) -> Iterator[Step]:
    """The scripted kinematic walk with the drift model of the encoder odometry."""
    starts = [pose2d_from_transform(T) for T in walk.torso0]
    encs = [EncoderDrift(starts[i], rng) for i in range(2)]
    for k in range(frames):
        t = k / FPS
        s = min(SPEED * t, STRAIGHT + ARC_LENGTH)
        torsos = walk.place(s, t)
        enc = [encs[i].step(nominal_chest(walk, i, s)) for i in range(2)]
        yield Step(torsos, enc)


def dynamic_steps(walk: Walk, rec: Any) -> Iterator[Step]:
    """The walking controller's pair walk replayed, with the env's leg odometry."""
    model, data = walk.scene.model, walk.data
    for k in range(len(rec.times)):
        data.qpos[:] = rec.qpos[k]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        torsos = [body_pose(model, data, f"r{i + 1}/torso") for i in range(2)]
        yield Step(torsos, [rec.odometry[f"r{i + 1}"][k] for i in range(2)])


class DepthSensor(NamedTuple):
    """The head cameras' depth model (``envs.depth_model``) with its seeded noise.

    Attributes:
        noise_std: depth noise at 1 m, growing with the square of the depth [m].
        edge_dropout: probability that a pixel at a depth edge has no return [-].
        rng: the noise's generator.
    """

    noise_std: float
    edge_dropout: float
    rng: np.random.Generator

    def read(self, depth: np.ndarray) -> np.ndarray:
        """What the sensor reads of a rendered depth image [m] (0: no return)."""
        noise = (
            self.rng.normal(0.0, self.noise_std, depth.shape).astype(np.float32) if self.noise_std else None
        )
        dropout = self.rng.random(depth.shape) < self.edge_dropout if self.edge_dropout else None
        return observed_depth(depth, CotransportOptions().depth_range, noise, dropout)


class Step(NamedTuple):
    """One frame of a walk: true torso poses (metrics only) and the encoder odometry."""

    torsos: list[np.ndarray]
    encoder: list[Any]


def mapping_modes() -> dict[str, MappingOptions]:
    """The mapper variants: its defaults, log-odds, the pipeline's options, and two refinements.

    ``points3``: the pipeline's, a hit needing 3 points in a cell in one image; ``carving``: that,
    with free space carved along the rays below 0.1 m.
    """
    from baseline.policy import default_stage_options

    base = {**default_stage_options("mapping").__dict__, "resolution": RESOLUTION}
    return {
        "deterministic": MappingOptions(),
        "log_odds": MappingOptions(mode="log_odds"),
        "pipeline": MappingOptions(**base),
        "points3": MappingOptions(**{**base, "min_cell_points": 3}),
        "carving": MappingOptions(**{**base, "min_cell_points": 3, "carve_height": 0.1}),
    }


def map_walk(walk: Walk, steps: Iterator[Step], every: int, sensor: DepthSensor) -> dict[str, Any]:
    """VO + fusion every frame for both robots; every ``every`` frames, add the depth images."""
    model, data = walk.scene.model, walk.data
    partner = pose2d_from_transform(invert(walk.torso0[0]) @ walk.torso0[1])
    own_fps = pair_footprints((0.0, 0.0, 0.0), partner)
    starts = [pose2d_from_transform(T) for T in walk.torso0]
    vos = [VisualOdometry(walk.K) for _ in range(2)]
    fusions = [OdometryFusion(starts[i]) for i in range(2)]
    modes = mapping_modes()
    mappers = {
        (pose_src, mode): [OccupancyMapper(SHAPE, ORIGIN, opts) for _ in range(2)]
        for pose_src in ("fused", "truth")
        for mode, opts in modes.items()
    }
    map_time: dict[str, list[float]] = {mode: [] for mode in modes}
    fused: list[Any] = []
    truth: list[Any] = []
    for k, step in enumerate(steps):
        fused, depths, cams = [], [], []
        for i, cam in enumerate(CAMERAS):
            torso = step.torsos[i]
            C_now = invert(torso) @ walk.views.camera_pose(data, cam)  # head kinematics
            lift = make_transform(np.eye(3), np.array([0.0, 0.0, float(torso[2, 3])]))
            rgb = walk.views.rgb(data, cam)
            depth = sensor.read(walk.views.depth(data, cam))
            mask = footprint_pixel_mask(depth, walk.K, lift @ C_now, own_fps, 0.02)
            vo = vos[i].update(rgb, depth, mask)
            fused.append(fusions[i].update(step.encoder[i], vo, C_now).pose)
            depths.append(depth)
            cams.append(lift @ C_now)  # camera above the chest's ground point
        truth = [pose2d_from_transform(T) for T in step.torsos]
        if k % every:
            continue
        for (pose_src, mode), ms in mappers.items():
            poses = fused if pose_src == "fused" else truth
            exclude = pair_footprints(poses[0], poses[1])
            for i in range(2):
                cam_w = transform_from_pose2d(poses[i]) @ cams[i]
                t1 = time.perf_counter()
                ms[i].update(depths[i], walk.K, cam_w, exclude)
                map_time[mode].append(time.perf_counter() - t1)
    mujoco.mj_kinematics(model, data)
    obstacle_geoms = list(walk.scene.obstacle_geoms)
    truth_all = truth_grid(model, data, np.array([*obstacle_geoms, *walk.scene.wall_geoms]))
    per_obstacle = [truth_grid(model, data, np.array([g])) for g in obstacle_geoms]
    results: dict[str, Any] = {}
    for (pose_src, mode), ms in mappers.items():
        grids = {"r1": ms[0].grid(), "r2": ms[1].grid()}
        grids["fused"] = fuse_grids([grids["r1"], grids["r2"]])
        for name, g in grids.items():
            results[f"{pose_src}/{mode}/{name}"] = score(g, truth_all, per_obstacle)
    pose_err = [float(np.hypot(a[0] - b[0], a[1] - b[1])) for a, b in
                zip(fused, truth, strict=True)]  # fmt: skip
    return {
        "grids": results,
        "final_fused_pose_error_m": pose_err,
        "map_ms_per_image": {mode: 1e3 * float(np.mean(t)) for mode, t in map_time.items()},
    }


def print_grids(title: str, result: dict[str, Any]) -> None:
    rows = []
    for key, sc in result["grids"].items():
        pose_src, mode, name = key.split("/")
        rows.append([pose_src, mode, name, sc["precision"], sc["precision_strict"], sc["recall"],
                     f"{sc['detected']}/{sc['obstacles']}", sc["occupied_cells"]])  # fmt: skip
    print_table(
        title,
        ["poses", "mode", "grid", "precision", "strict", "recall", "detected", "occupied"],
        rows,
    )
    err = result["final_fused_pose_error_m"]
    cost = ", ".join(f"{mode} {ms:.2f}" for mode, ms in result["map_ms_per_image"].items())
    print(f"final fused pose error: r1 {err[0]:.3f} m, r2 {err[1]:.3f} m")
    print(f"mapping [ms per depth image]: {cost}")


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=int((STRAIGHT + ARC_LENGTH) / SPEED * FPS))
    p.add_argument("--every", type=int, default=3, help="map every N-th frame")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--depth-noise", type=float, default=0.0, help="depth noise std at 1 m [m]")
    p.add_argument("--edge-dropout", type=float, default=0.0, help="missing returns at depth edges [-]")
    p.add_argument(
        "--dynamic-walk", type=float, default=1.0,
        help="metres of the walking controller's pair walk, replayed in the same room (0: skip)",
    )  # fmt: skip
    args = p.parse_args()
    t0 = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    walk = build_walk("textured", OBSTACLES)
    if args.depth_noise < 0 or not 0 <= args.edge_dropout <= 1:
        p.error(
            f"need --depth-noise >= 0 and --edge-dropout in [0, 1], got {args.depth_noise}, "
            f"{args.edge_dropout}"
        )
    sensor = DepthSensor(args.depth_noise, args.edge_dropout, np.random.default_rng(args.seed + 1))
    kinematic = map_walk(walk, kinematic_steps(walk, args.frames, rng), args.every, sensor)
    length = min(SPEED * args.frames / FPS, STRAIGHT + ARC_LENGTH)
    print_grids(f"Occupancy grid after a {length:.2f} m kinematic walk ({RESOLUTION} m cells)", kinematic)
    dynamic = None
    if args.dynamic_walk > 0:
        rec = record_pair_walk(args.dynamic_walk, 0.0, max_time=args.dynamic_walk / 0.05 + 5.0)
        dynamic = map_walk(walk, dynamic_steps(walk, rec), args.every, sensor)
        dynamic.update({"recorded_s": float(rec.times[-1]), "fallen": bool(rec.fallen)})
        print_grids(
            f"Occupancy grid after the walking controller's pair walk ({args.dynamic_walk} m "
            f"planned, {rec.times[-1]:.1f} s{', FELL' if rec.fallen else ''}), replayed",
            dynamic,
        )
    walk.views.close()
    write_json(args.json, {
        "kinematic_walk": kinematic, "dynamic_walk": dynamic, "resolution": RESOLUTION,
        "origin": ORIGIN, "shape": SHAPE, "wall_s": time.perf_counter() - t0,
        "depth_noise_std": args.depth_noise, "edge_dropout": args.edge_dropout,
    })  # fmt: skip


if __name__ == "__main__":
    main()
