"""One episode of the scripted pipeline, measured: ``run_episode`` and ``EpisodeMetrics``.

Per episode (ground truth from ``infos``, for metrics only): success (table delivered and settled,
no fall, no collision), collisions, falls, time, table path length, mean velocity, sync error in X,
Y and yaw (mean and std), hand oscillation, clearance, the table's deviation from its plan (true and
believed), planner statistics; per-tick traces for the plots.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from envs.fault_sets import FAULT_SETS
from envs.se2 import difference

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
    max_cycles = int(round(max_seconds / 0.01))
    env, spec, policy = _episode_set_up(map_name, fault, sync, max_cycles, policy_options, env_options)
    reset_options = {**fault_set_of(fault, spec).reset, "start_jitter": start_jitter,
                     "posture_jitter": posture_jitter}  # fmt: skip
    obs, infos = env.reset(seed=seed, options=reset_options)
    obs_goal = np.asarray(obs["r1"]["goal"], dtype=float)  # the goal in the map frame
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    metrics = EpisodeMetrics(map=str(map_name), seed=seed, faults=fault, sync=sync, start_jitter=start_jitter,
                             posture_jitter=posture_jitter)  # fmt: skip
    writer = None
    if video is not None:
        from envs.video import VideoOptions
        from evaluation.video import EpisodeVideo

        writer = EpisodeVideo(video, env, video_options or VideoOptions(), spec.name)
    bar = _Progress(max_cycles, f"{map_name} seed {seed} {fault}") if progress else None
    to_map = _MapFrame(np.array([spec.goal.x, spec.goal.y, spec.goal.theta]), obs_goal)
    recorder = _Recorder(_Clearance(env), to_map)
    trace = recorder.trace
    start = time.perf_counter()
    info = infos["r1"]
    end = _EpisodeEnd()
    try:
        while env.agents:
            obs, _, _, _, infos = env.step(policy.act(obs))
            if infos:
                info = infos["r1"]
                recorder.tick(infos, policy, metrics, env.num_cycles)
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
    _finish(metrics, trace, info, policy, to_map)
    env.close()
    return metrics


def fault_set_of(fault: str, spec: Any) -> Any:
    """The named fault set on a map (``envs.fault_sets.fault_set``); an unknown name raises.

    Raises:
        ValueError: an unknown ``fault`` (the message lists the valid ones).
    """
    from envs.fault_sets import fault_set

    if fault not in FAULTS:
        raise ValueError(f"unknown fault {fault!r}; choices: {sorted(FAULTS)}")
    return fault_set(fault, spec)


def _episode_set_up(
    map_name: str, fault: str, sync: str, max_cycles: int, policy_options: Any, env_options: Any
) -> tuple[Any, Any, Any]:
    """The env (its map and fault set built in) and the policy for it: ``(env, map spec, policy)``."""
    from baseline.policy import ScriptedPolicy, ScriptedPolicyOptions
    from envs import cotransport_v1
    from envs.maps.resolve import resolve_map

    spec = resolve_map(map_name)
    faults = fault_set_of(fault, spec)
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
    return env, spec, ScriptedPolicy.for_env(env, opts)


class _Recorder:
    """The per-tick traces of an episode (ground truth and the policy's beliefs), for metrics and plots."""

    def __init__(self, clearance: _Clearance, to_map: _MapFrame) -> None:
        self.clearance = clearance
        self.to_map = to_map
        self.trace: dict[str, list] = {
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

    def tick(self, infos: dict, policy: Any, metrics: EpisodeMetrics, cycle: int) -> None:
        """Records one tick's infos and the policy's state; counts contacts and falls in ``metrics``."""
        trace, info = self.trace, infos["r1"]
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
        if touching or cycle % MARGIN_PERIOD_TICKS == 0:
            # A contact lasts less than a sampling period: its tick is sampled too.
            trace["clearance"].append((info["time"], self.clearance.sample()))
        walking = policy.plan is not None and policy.status.phase == "walking"
        if walking and cycle % MARGIN_PERIOD_TICKS == 0:
            due = policy.plan_clock()
            true_off = _track_error(policy.plan, self.to_map(trace["table"][-1]), due)
            believed_off = _track_error(policy.plan, policy.table_estimate(), due)
            trace["track"].append((info["time"], true_off, believed_off))


def _finish(metrics: EpisodeMetrics, trace: dict, info: dict, policy: Any, to_map: _MapFrame) -> None:
    """The episode's end, summary figures and traces into ``metrics``."""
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
        error = difference(truth, policy.table_estimate())
        metrics.estimate_error_m, metrics.estimate_error_yaw = float(np.hypot(*error[:2])), float(error[2])
    metrics.trace = trace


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
        from envs.se2 import compose, inverse

        self._origin = compose(goal_world, inverse(goal_map))

    @property
    def origin(self) -> np.ndarray:
        """The world pose of the map frame [m, m, rad] (a copy)."""
        return self._origin.copy()

    def __call__(self, pose: np.ndarray) -> np.ndarray:
        from envs.se2 import relative

        return relative(self._origin, pose)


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
