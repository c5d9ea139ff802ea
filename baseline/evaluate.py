"""Baseline evaluation: the scripted pipeline carries the table through maps; metrics, plots, videos.

    python -m baseline.evaluate --maps paper_1 --episodes 1 --out runs/eval [--json PATH]
        [--video [--video-fps 5] [--video-size 1280x720] [--video-speed 2] [--video-still 60]]
        [--seeds 0,1] [--faults blackout,slip,moved,plain,noise] [--sync reflection+visual]
        [--max-seconds 300] [--policy KEY=VALUE ...] [--env KEY=VALUE ...]

Per episode (ground truth from ``infos``, for metrics only): success (table delivered, no fall, no
collision), collisions, falls, time, table path length, mean velocity, sync error in X, Y and yaw
(mean and std), hand oscillation (peak-to-peak lateral motion of the hands' midpoint about the
table's path), planner statistics. Writes ``OUT/episodes.json``, ``OUT/episodes.csv``,
``OUT/<episode>_map.png`` (trajectories over the map), ``OUT/<episode>_sync.png`` (sync error over
time) and, with ``--video``, ``OUT/<episode>.mp4`` and a still ``OUT/<episode>.png``: the demo video
(``baseline.video``: a camera following the pair, the head cameras, the top-down map with what the
pair planned and mapped; ``--video-fps``, ``--video-size WxH``, ``--video-speed``,
``--video-still SECONDS``); prints summary tables. ``--policy`` overrides
plain fields of ``ScriptedPolicyOptions`` (``ScriptedPolicyOptions.with_overrides``; ``--sync``
sets the synchronisation mode); ``--env`` sets ``cotransport_v1`` options (``camera_rate_hz=7.5``).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from envs.fault_sets import FAULT_SETS

FAULTS = FAULT_SETS
"""Named fault sets of ``--faults`` (``envs.fault_sets``; the map's own moves apply too)."""


@dataclass
class EpisodeMetrics:
    """Metrics of one episode (ground truth, from the env's infos).

    Attributes:
        map: map name.
        seed: reset seed.
        faults: fault set name.
        sync: synchronisation mode.
        success: the table was delivered with no fall and no collision.
        termination: the env's end cause ("" when the time ran out).
        phase: the policy's last phase.
        reason: the policy's stop reason.
        collisions: ticks with a robot or the table touching an obstacle.
        fell: a robot fell.
        time_s: simulated duration [s].
        wall_s: wall-clock duration [s].
        real_time_factor: simulated seconds per wall second.
        path_length_m: table-centre path length, over a 1 s moving average (sway excluded) [m].
        mean_velocity: path length over the episode's time [m/s].
        start_jitter: the env's ``start_jitter`` bounds (None: the map's start) [m, m, rad].
        posture_jitter: the env's ``posture_jitter`` bound [rad].
        final_distance_m: table-centre distance to the goal at the end [m] (at settle when
            delivered); ``final_yaw_rad`` the table's absolute yaw error then [rad].
        goal_entry_time_s: when the table centre first came within the goal's tolerances (NaN:
            never) [s]; delivery needs the pair to settle there afterwards (``cotransport_v1``).
        estimate_error_m: at the end, the distance between the table centre where the policy
            believes it is (``ScriptedPolicy.table_estimate``) and where it is, in the map frame
            [m]; ``estimate_error_yaw`` the same for the yaw [rad]. An arrived pair that believes
            it is on the goal ends ``final_distance_m`` off by about this much.
        sync_x_mean: mean X sync error [m]; ``sync_x_std`` its std, likewise Y [m] and yaw [rad].
        hand_oscillation_mm: peak-to-peak lateral deviation of the table centre from its
            smoothed path while walking [mm].
        max_hand_drift_mm: largest hand-weld gap [mm].
        plans: plans made (first + replans).
        first_solution_ms: time to the first ARA* solution [ms].
        plan_expansions: expansions of the first plan.
        min_clearance_m: the closest any collision geom of the robots or the table came to an
            obstacle or a wall over the episode, sampled every ``MARGIN_PERIOD_TICKS`` and on every
            tick with a contact (0 or less: touching; capped at ``CLEARANCE_RANGE``) [m].
        track_error_max_m: the farthest the table centre strayed from the table path of the plan
            the pair was following (from the part of it due within ``TRACK_WINDOW_S``), sampled
            every ``MARGIN_PERIOD_TICKS`` while it walked (the gait's sway included; NaN when it
            never walked a plan) [m]; ``track_error_mean_m`` its mean.
            With ``min_clearance_m`` it says how a collision came about: a path planned closer to
            an obstacle than the pair strays from it.
        belief_track_error_max_m: the same for where the policy believes the table centre is
            (``ScriptedPolicy.table_estimate``): what its controllers see of their tracking. Small
            beside ``track_error_max_m``, the pair strayed because its estimate was off, not
            because it walked off what it believed [m].
    """

    map: str
    seed: int
    faults: str
    sync: str
    success: bool = False
    start_jitter: tuple[float, float, float] | None = None
    posture_jitter: float = 0.0
    termination: str = ""
    phase: str = ""
    reason: str = ""
    collisions: int = 0
    fell: bool = False
    time_s: float = 0.0
    wall_s: float = 0.0
    real_time_factor: float = 0.0
    path_length_m: float = 0.0
    mean_velocity: float = 0.0
    final_distance_m: float = math.nan
    final_yaw_rad: float = math.nan
    goal_entry_time_s: float = math.nan
    estimate_error_m: float = math.nan
    estimate_error_yaw: float = math.nan
    sync_x_mean: float = math.nan
    sync_x_std: float = math.nan
    sync_y_mean: float = math.nan
    sync_y_std: float = math.nan
    sync_yaw_mean: float = math.nan
    sync_yaw_std: float = math.nan
    hand_oscillation_mm: float = math.nan
    max_hand_drift_mm: float = 0.0
    plans: int = 0
    first_solution_ms: float = math.nan
    plan_expansions: int = 0
    min_clearance_m: float = math.nan
    track_error_max_m: float = math.nan
    track_error_mean_m: float = math.nan
    belief_track_error_max_m: float = math.nan
    trace: dict[str, list] = field(default_factory=dict, repr=False)


EPISODE_ENV_OPTIONS = ("map", "faults", "max_cycles", "start_jitter", "posture_jitter")
"""The env options :func:`run_episode` sets itself (from its map, fault and time limit)."""

MARGIN_PERIOD_TICKS = 10
"""Ticks between two samples of the clearance and the tracking error (0.1 s)."""
CLEARANCE_RANGE = 0.3
"""Clearances beyond this are not resolved (``min_clearance_m`` is capped there) [m]."""


class _Clearance:
    """Ground truth: how close the robots' and the table's collision geoms are to the obstacles.

    Each sample takes the signed distance (``mujoco.mj_geomDistance``) of every pair of a moving
    collision geom (robots, table) and a fixed one (obstacles, walls) whose bounding spheres come
    within ``CLEARANCE_RANGE`` of each other; geoms that collide with nothing (visual meshes) are
    left out.

    Args:
        env: the ``cotransport_v1`` env.
    """

    def __init__(self, env: Any) -> None:
        model = env.model
        collides = (model.geom_contype | model.geom_conaffinity) != 0
        movers = np.concatenate([*env.scene.robot_geoms, env.scene.table_geoms]).astype(int)
        self._model, self._data = model, env.data
        self._movers = movers[collides[movers]]
        self._fixed = np.concatenate([env.scene.obstacle_geoms, env.scene.wall_geoms]).astype(int)
        self._reach = model.geom_rbound[self._movers][:, None] + model.geom_rbound[self._fixed][None, :]

    def sample(self) -> float:
        """The smallest signed distance now, capped at ``CLEARANCE_RANGE`` [m]."""
        import mujoco

        if len(self._fixed) == 0 or len(self._movers) == 0:
            return CLEARANCE_RANGE
        xpos = self._data.geom_xpos
        centres = np.linalg.norm(xpos[self._movers][:, None, :] - xpos[self._fixed][None, :, :], axis=2)
        best = CLEARANCE_RANGE
        for i, j in np.argwhere(centres - self._reach < CLEARANCE_RANGE):
            d = mujoco.mj_geomDistance(
                self._model, self._data, int(self._movers[i]), int(self._fixed[j]), CLEARANCE_RANGE, None
            )
            best = min(best, float(d))
        return best


TRACK_WINDOW_S = 5.0
"""The tracking error looks for the nearest plan pose within this much plan time of the due one [s]."""


def _track_error(plan: Any, table_in_map: np.ndarray, due: float) -> float:
    """Distance of the table centre (map frame) from the plan's table path near where it is due [m].

    The nearest of the plan's table positions whose plan time lies within ``TRACK_WINDOW_S`` of
    ``due``: a pair late or early on its plan by up to that much is measured across the path, and
    a part of the path it passes again at another time (a path that comes back) does not count.

    Args:
        plan: the plan (``table`` (N, 3) in the map frame, ``times`` (N,) [s]).
        table_in_map: the table centre's pose ``(x, y, yaw)`` in the map frame [m, m, rad].
        due: the plan time due now (``ScriptedPolicy.plan_clock``) [s].
    """
    path = np.asarray(plan.table, dtype=float)
    lag = np.abs(np.asarray(plan.times, dtype=float) - due)
    near = lag <= TRACK_WINDOW_S
    if not near.any():  # a clock past either end: the nearest end
        near[np.argmin(lag)] = True
    return float(np.min(np.hypot(path[near, 0] - table_in_map[0], path[near, 1] - table_in_map[1])))


def run_episode(
    map_name: str,
    seed: int,
    fault: str = "none",
    sync: str = "reflection+visual",
    max_seconds: float = 300.0,
    video: Path | None = None,
    progress: bool = True,
    policy_options: Any = None,
    env_options: dict[str, Any] | None = None,
    start_jitter: tuple[float, float, float] | None = None,
    posture_jitter: float = 0.0,
    video_options: Any = None,
) -> EpisodeMetrics:
    """Runs one episode of the scripted pipeline and measures it.

    Args:
        map_name: a map for ``cotransport_v1``.
        seed: reset seed.
        fault: a key of ``FAULTS``.
        sync: synchronisation mode (``baseline.policy.SYNC_MODES``).
        max_seconds: simulated time limit [s].
        video: MP4 path for the demo video (``baseline.video``), or None.
        progress: show a progress bar on stderr.
        policy_options: ``ScriptedPolicyOptions`` (its ``sync`` is replaced by ``sync``).
        env_options: further ``cotransport_v1`` options (``{"camera_rate_hz": 7.5}``); the map,
            the faults, the jitter and the episode length come from the other arguments.
        start_jitter: the start pose's jitter bounds ``(dx, dy, dtheta)`` [m, m, rad] (None: off),
            drawn from ``seed`` with the fault set's noise and ranges.
        posture_jitter: the joint angles' jitter bound [rad].
        video_options: the video's ``envs.video.VideoOptions`` (None: the defaults).

    Returns:
        The episode's metrics (with per-tick traces for plots).

    Raises:
        ValueError: an unknown ``fault``; an ``OptionsError`` (a ``ValueError``) for
            ``env_options`` that name the map, the faults or ``max_cycles``; a ``ConfigError``
            (also a ``ValueError``) for an env option the env rejects.
    """
    from baseline.policy import ScriptedPolicy, ScriptedPolicyOptions
    from envs import cotransport_v1
    from envs.cotransport_v1 import resolve_map
    from envs.fault_sets import fault_set

    if fault not in FAULTS:
        raise ValueError(f"unknown fault {fault!r}; choices: {sorted(FAULTS)}")
    spec = resolve_map(map_name)
    faults = fault_set(fault, spec)
    reset_options = {**faults.reset, "start_jitter": start_jitter, "posture_jitter": posture_jitter}
    max_cycles = int(round(max_seconds / 0.01))
    extra = dict(env_options or {})
    taken = sorted(set(EPISODE_ENV_OPTIONS) & set(extra))
    if taken:
        from baseline.errors import OptionsError

        raise OptionsError(
            f"env_options {taken}: set by run_episode's map_name, fault, jitter and max_seconds"
        )
    env = cotransport_v1.parallel_env(map=spec, max_cycles=max_cycles, **faults.build, **extra)
    opts = policy_options or ScriptedPolicyOptions()
    opts = ScriptedPolicyOptions(**{**opts.__dict__, "sync": sync})
    policy = ScriptedPolicy.for_env(env, opts)
    obs, infos = env.reset(seed=seed, options=reset_options)
    obs_goal = np.asarray(obs["r1"]["goal"], dtype=float)  # the goal in the map frame
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    metrics = EpisodeMetrics(map=str(map_name), seed=seed, faults=fault, sync=sync, start_jitter=start_jitter,
                             posture_jitter=posture_jitter)  # fmt: skip
    trace: dict[str, list] = {
        "t": [],
        "sync": [],
        "table": [],
        "r1": [],
        "r2": [],
        "fused_r1": [],
        "fused_r2": [],
        "clearance": [],  # (time [s], clearance [m]), every MARGIN_PERIOD_TICKS and on contacts
        "track": [],  # (time [s], true, believed tracking error [m]) while walking a plan
    }
    writer = None
    if video is not None:
        from baseline.video import EpisodeVideo
        from envs.video import VideoOptions

        writer = EpisodeVideo(video, env, video_options or VideoOptions(), spec.name)
    bar = _Progress(max_cycles, f"{map_name} seed {seed} {fault}") if progress else None
    clearance = _Clearance(env)
    to_map = _MapFrame(np.array([spec.goal.x, spec.goal.y, spec.goal.theta]), obs_goal)
    start = time.perf_counter()
    info = infos["r1"]
    end = _EpisodeEnd()
    try:
        while env.agents:
            obs, _, _, _, infos = env.step(policy.act(obs))
            if infos:
                info = infos["r1"]
                trace["t"].append(info["time"])
                trace["sync"].append(np.asarray(info["sync_error"], float))
                trace["table"].append(np.asarray(info["table_pose"], float))
                trace["r1"].append(np.asarray(infos["r1"]["torso_pose"], float))
                trace["r2"].append(np.asarray(infos["r2"]["torso_pose"], float))
                trace["fused_r1"].append(policy.status.fused_poses["r1"].copy())
                trace["fused_r2"].append(policy.status.fused_poses["r2"].copy())
                touching = bool(infos["r1"]["robot_collision"] or infos["r2"]["robot_collision"]
                                or info["table_collision"])  # fmt: skip
                metrics.collisions += int(touching)
                metrics.fell |= bool(infos["r1"]["fallen"] or infos["r2"]["fallen"])
                metrics.max_hand_drift_mm = max(metrics.max_hand_drift_mm, 1000 * info["hand_drift"])
                if touching or env.num_cycles % MARGIN_PERIOD_TICKS == 0:
                    # A contact lasts less than a sampling period: its tick is sampled too.
                    trace["clearance"].append((info["time"], clearance.sample()))
                walking = policy.plan is not None and policy.status.phase == "walking"
                if walking and env.num_cycles % MARGIN_PERIOD_TICKS == 0:
                    due = policy.plan_clock()
                    true_off = _track_error(policy.plan, to_map(trace["table"][-1]), due)
                    believed_off = _track_error(policy.plan, policy.table_estimate(), due)
                    trace["track"].append((info["time"], true_off, believed_off))
            if writer is not None and writer.due(env.num_cycles) and info:
                writer.record(env.data, obs, info, policy, to_map.origin)
            if bar is not None:
                bar.update(1)
            if end.update(policy.status, trace):
                break
    finally:
        if writer is not None:
            writer.close()
        if bar is not None:
            bar.close()
    metrics.wall_s = time.perf_counter() - start
    metrics.termination = info.get("termination", "")
    metrics.phase = policy.status.phase
    metrics.reason = policy.status.reason
    _summarise(metrics, trace, info, policy)
    if trace["clearance"]:
        metrics.min_clearance_m = float(min(c for _, c in trace["clearance"]))
    if trace["track"]:
        _, true_off, believed_off = np.array(trace["track"]).T
        metrics.track_error_max_m, metrics.track_error_mean_m = float(true_off.max()), float(true_off.mean())
        metrics.belief_track_error_max_m = float(believed_off.max())
    if trace["table"]:
        truth = to_map(trace["table"][-1])
        error = _pose_error(policy.table_estimate(), truth)
        metrics.estimate_error_m, metrics.estimate_error_yaw = float(np.hypot(*error[:2])), float(error[2])
    metrics.trace = trace
    env.close()
    return metrics


class _EpisodeEnd:
    """When an episode is over: nothing more happens.

    The pair arrived (by its own estimate) and stood still for 5 s, or stopped (no safe path) and
    still for 10 s since it last moved to try again. A pair arrived within the goal's tolerances
    is delivered by the env after its ``settle_time`` (2 s) of standing still, before this ends it.

    Arrived counts from the first tick the policy has seen itself arrived: the walkers finish their
    trajectory on one tick and the policy checks the arrival (``_correct_arrival``: off the goal,
    it walks the rest) on the next. Ending on the first tick, as the versions before 2026-12-20
    did, cut that check off whenever the table had already been still for 2 s: on paper_4 (its
    seed 0, ``correction_carry=true``) the pair ended 11.9 cm off the goal, 6.9 cm by its estimate
    with no correction made.
    """

    def __init__(self, arrived_ticks: int = 500, stopped_ticks: int = 1000) -> None:
        self.arrived_ticks = arrived_ticks
        self.stopped_ticks = stopped_ticks
        self._arrived_for = 0
        self._stopped_for = 0
        self._retries = (0, 0)  # the stopped pair's moves and head scans so far

    def update(self, status: Any, trace: dict[str, list]) -> bool:
        """Counts one tick of the policy's ``status``; True when the episode is over."""
        tried, self._retries = self._retries, (status.repositions, status.head_scans)
        self._arrived_for = self._arrived_for + 1 if status.phase == "arrived" else 0
        stopped = status.phase == "stopped" and tried == self._retries
        self._stopped_for = self._stopped_for + 1 if stopped else 0
        over = self._arrived_for > self.arrived_ticks or self._stopped_for > self.stopped_ticks
        return over and _settled(trace)


class _MapFrame:
    """World poses into the policy's map frame, the one that puts the goal at ``goal_map`` [m, m, rad]."""

    def __init__(self, goal_world: np.ndarray, goal_map: np.ndarray) -> None:
        from envs.sensors import compose, inverse

        self._origin = compose(goal_world, inverse(goal_map))

    @property
    def origin(self) -> np.ndarray:
        """The world pose of the map frame [m, m, rad] (a copy)."""
        return self._origin.copy()

    def __call__(self, pose: np.ndarray) -> np.ndarray:
        from envs.sensors import relative

        return relative(self._origin, pose)


def _pose_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``estimate - truth`` with the yaw wrapped to [-pi, pi) [m, m, rad]."""
    from envs.sensors import wrap_angle

    e = np.asarray(estimate, dtype=float) - np.asarray(truth, dtype=float)
    e[2] = wrap_angle(float(e[2]))
    return e


def _settled(trace: dict[str, list]) -> bool:
    """The table has not moved for 2 s (the policy stands still after arriving or stopping)."""
    if len(trace["table"]) < 200:
        return False
    recent = np.array(trace["table"][-200:])
    return float(np.ptp(recent[:, 0]) + np.ptp(recent[:, 1])) < 0.005


def _summarise(m: EpisodeMetrics, trace: dict[str, list], info: dict, policy: Any) -> None:
    m.time_s = float(trace["t"][-1]) if trace["t"] else 0.0
    m.real_time_factor = m.time_s / m.wall_s if m.wall_s > 0 else 0.0
    m.final_distance_m = float(info.get("distance_to_goal", math.nan))
    m.final_yaw_rad = float(info.get("yaw_to_goal", math.nan))
    entry = info.get("goal_entry_time")
    m.goal_entry_time_s = math.nan if entry is None else float(entry)
    table = np.array(trace["table"]) if trace["table"] else np.zeros((0, 3))
    if len(table) > 1:
        # The table's path and speed over a 1 s moving average: the gait's sway is not travel.
        k = max(1, min(101, len(table) // 2 * 2 - 1))
        kernel = np.ones(k) / k
        smooth = np.stack([np.convolve(table[:, j], kernel, mode="valid") for j in (0, 1)], axis=1)
        m.path_length_m = float(np.sum(np.hypot(*np.diff(smooth, axis=0).T))) if len(smooth) > 1 else 0.0
        m.mean_velocity = m.path_length_m / m.time_s if m.time_s > 0 else 0.0
        # Lateral oscillation about that moving average.
        if k >= 3:
            body = table[k // 2 : k // 2 + len(smooth)]
            heading = body[:, 2]
            lateral = -(body[:, 0] - smooth[:, 0]) * np.sin(heading) + (body[:, 1] - smooth[:, 1]) * np.cos(
                heading
            )
            m.hand_oscillation_mm = float(1000 * np.ptp(lateral))
    sync = np.array(trace["sync"]) if trace["sync"] else np.zeros((0, 3))
    if len(sync):
        m.sync_x_mean, m.sync_y_mean, m.sync_yaw_mean = (float(v) for v in sync.mean(axis=0))
        m.sync_x_std, m.sync_y_std, m.sync_yaw_std = (float(v) for v in sync.std(axis=0))
    m.success = m.termination == "goal_reached" and m.collisions == 0 and not m.fell
    m.plans = policy.status.plans
    if policy.status.plan_results:
        first = policy.status.plan_results[0]
        if first.iterations:
            m.first_solution_ms = 1000 * float(first.iterations[0].time)
            m.plan_expansions = int(first.expansions)


class _Progress:
    """A minimal progress bar on stderr (tqdm when installed)."""

    def __init__(self, total: int, label: str) -> None:
        try:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit="tick", file=sys.stderr, mininterval=1.0)
        except ImportError:  # pragma: no cover - tqdm is a dependency
            self._bar = None

    def update(self, n: int) -> None:
        if self._bar is not None:
            self._bar.update(n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def plot_episode(m: EpisodeMetrics, out: Path, map_name: str) -> list[Path]:
    """Draws the trajectories over the map, the sync error, and the clearance and tracking error.

    Returns:
        The PNG paths.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from envs.cotransport_v1 import resolve_map
    from envs.maps.region import map_stem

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
    from benchmarks.common import print_table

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


def main(argv: list[str] | None = None) -> list[EpisodeMetrics]:
    """Command line entry point."""
    from baseline.policy import SYNC_MODES
    from baseline.video import add_video_arguments, video_options
    from benchmarks.common import add_env_argument, add_policy_argument, env_options, policy_options
    from envs.cotransport_v1 import resolve_map
    from envs.errors import CotransportError
    from envs.maps.region import ROS_FORMS, map_stem, split_maps

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--maps", default="paper_1", help=f"comma-separated maps: names, generated:SEED, YAML "
                   f"files, {ROS_FORMS}")  # fmt: skip
    p.add_argument("--episodes", type=int, default=1, help="episodes per map and fault (seeds 0..N-1)")
    p.add_argument("--seeds", default=None, help="comma-separated seeds (overrides --episodes)")
    p.add_argument("--faults", default="none", help=f"comma-separated fault sets: {sorted(FAULTS)}")
    p.add_argument("--sync", default="reflection+visual", choices=SYNC_MODES)
    p.add_argument("--max-seconds", type=float, default=300.0)
    p.add_argument("--video", action="store_true", help="write a demo MP4 (and a still PNG) per episode")
    add_video_arguments(p)
    p.add_argument("--out", type=Path, default=Path("runs/eval"))
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--no-progress", action="store_true")
    add_policy_argument(p)
    add_env_argument(p)
    args = p.parse_args(argv)
    options = policy_options(p, args)
    env = env_options(p, args)
    video = video_options(p, args)
    seeds = [int(s) for s in args.seeds.split(",")] if args.seeds else list(range(args.episodes))
    faults = args.faults.split(",")
    for f in faults:
        if f not in FAULTS:
            p.error(f"unknown fault {f!r}; choices: {', '.join(sorted(FAULTS))}")
    maps = split_maps(args.maps)
    try:
        for map_name in dict.fromkeys(maps):
            resolve_map(map_name)  # a map that does not load stops the run before any episode
    except CotransportError as exc:
        p.error(str(exc))
    rows = []
    args.out.mkdir(parents=True, exist_ok=True)
    for map_name in maps:
        for fault in faults:
            for seed in seeds:
                stem = f"{map_stem(map_name)}_s{seed}_{fault}"
                m = run_episode(
                    map_name, seed, fault, args.sync, args.max_seconds,
                    args.out / f"{stem}.mp4" if args.video else None, not args.no_progress, options, env,
                    video_options=video,
                )  # fmt: skip
                plot_episode(m, args.out, map_name)
                rows.append(m)
    print_summary(rows)
    write_results(rows, args.out, args.json)
    print(f"\nwrote {args.out}/episodes.json, episodes.csv and plots")
    return rows


if __name__ == "__main__":
    main()
