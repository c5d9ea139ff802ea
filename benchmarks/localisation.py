"""Localisation of the pair during a whole scripted-pipeline episode, against ground truth.

    python -m benchmarks.localisation [--json PATH] [--map paper_5] [--seconds 40] [--every 5]
        [--policy KEY=VALUE ...]

Every ``--every`` seconds of one episode (the scripted pipeline, cameras on, seed 0) it prints, per
robot: the fused pose's error in the map frame (robot 1's start torso), and over the window the leg
odometry's error along the robot's own heading (the walking controller's estimate from encoders, FSRs
and gyro, the fusion's proprioceptive input: blind to foot slip) and the share of valid visual-odometry
frames, the stance feet's ground-truth slide along the heading during single supports, and the visual
odometry's own camera heading against the true camera's (``VO cam yaw``: the heading of the camera's
optical axis, the odometry's segment aligned with the truth at its first frame; the error the
odometry hands the fusion, before the innovation gate and the encoders). The
episode's metrics stay with ``evaluation.evaluate``; this script looks at where the fused
pose goes wrong.
"""

from __future__ import annotations

import numpy as np

from benchmarks.common import add_policy_argument, parser, policy_options, print_table, write_json
from envs.se2 import wrap_angle

AGENTS = ("r1", "r2")


class _StanceSlip:
    """Ground-truth slide of each robot's stance foot along its heading, summed over single supports."""

    def __init__(self, env) -> None:
        import mujoco

        body = mujoco.mjtObj.mjOBJ_BODY
        self.data = env.data
        self.ankle = {
            (a, side): mujoco.mj_name2id(env.model, body, f"{a}/{side[0]}_ankle")
            for a in AGENTS
            for side in ("left", "right")
        }
        self.torso = {a: mujoco.mj_name2id(env.model, body, f"{a}/torso") for a in AGENTS}
        self.last: dict[str, tuple[str, np.ndarray]] = {}
        self.window = {a: 0.0 for a in AGENTS}

    def update(self, policy) -> None:
        """Adds this tick's slide (the planned support foot of each controller) [m]."""
        for a in AGENTS:
            walker = policy.walkers[a]
            support = walker.timeline.state(walker.time).support
            if support not in ("left", "right"):
                self.last.pop(a, None)
                continue
            p = self.data.xpos[self.ankle[(a, support)]][:2].copy()
            prev = self.last.get(a)
            if prev is not None and prev[0] == support:
                r = self.data.xmat[self.torso[a]].reshape(3, 3)
                heading = np.array([r[0, 0], r[1, 0]]) / np.hypot(r[0, 0], r[1, 0])
                self.window[a] += float((p - prev[1]) @ heading)
            self.last[a] = (support, p)

    def take(self, agent: str) -> float:
        """The slide since the last call for ``agent`` [mm]."""
        out, self.window[agent] = 1000.0 * self.window[agent], 0.0
        return out


class _CameraHeading:
    """The visual odometry's camera heading against the true camera's, per robot [mrad]."""

    def __init__(self, env) -> None:
        self.data = env.data
        self.camera = {a: env.model.camera(f"{a}/head_camera").id for a in AGENTS}
        self.base: dict[str, tuple[int, np.ndarray]] = {}  # segment, its frame in the world
        self.seen: dict[str, object] = {}
        self.error = {a: float("nan") for a in AGENTS}

    def true_camera(self, agent: str) -> np.ndarray:
        """The true OpenCV camera pose (4 x 4) in the world (MuJoCo's camera looks along -z, y up)."""
        from baseline.perception.transforms import MUJOCO_FROM_OPENCV, make_transform

        c = self.camera[agent]
        return make_transform(self.data.cam_xmat[c].reshape(3, 3), self.data.cam_xpos[c]) @ MUJOCO_FROM_OPENCV

    def update(self, policy) -> None:
        """Takes each robot's newest visual-odometry frame (called after ``act``, before ``step``)."""
        from baseline.perception.transforms import invert

        for a in AGENTS:
            res = policy.vo[a].last_result
            new = res is not None and res is not self.seen.get(a)
            self.seen[a] = res
            if not new or not res.valid:
                continue
            truth = self.true_camera(a)
            if a not in self.base or self.base[a][0] != res.segment:
                self.base[a] = (res.segment, truth @ invert(res.pose))
            est = self.base[a][1] @ res.pose
            heading = [float(np.arctan2(T[1, 2], T[0, 2])) for T in (est, truth)]
            self.error[a] = 1000.0 * wrap_angle(heading[0] - heading[1])


def _window(policy, infos, to_map, last, valid, slip, camera) -> list[dict[str, float | str]]:
    """The rows of one window (see :func:`run`); updates ``last`` and empties ``valid`` and ``slip``."""
    from envs.se2 import compose, inverse

    rows = []
    for a in AGENTS:
        truth = np.asarray(infos[a]["torso_pose"], dtype=float)
        leg = np.asarray(policy.walkers[a].last_estimate.torso_planar, dtype=float)
        err = np.asarray(policy.status.fused_poses[a], dtype=float) - compose(to_map, truth)
        fwd = lat = leg_yaw = float("nan")
        if a in last:
            d_leg = compose(inverse(last[a][0]), leg)
            d_true = compose(inverse(last[a][1]), truth)
            fwd, lat = (1000.0 * float(d_leg[i] - d_true[i]) for i in (0, 1))
            leg_yaw = 1000.0 * wrap_angle(float(d_leg[2] - d_true[2]))
        last[a] = (leg, truth)
        frames = valid[a]
        rows.append(
            {
                "time": float(infos[a]["time"]),
                "robot": a,
                "phase": policy.status.phase,
                "fused_xy_mm": 1000.0 * float(np.hypot(err[0], err[1])),
                "fused_yaw_mrad": 1000.0 * wrap_angle(float(err[2])),
                "leg_forward_mm": fwd,
                "leg_lateral_mm": lat,
                "leg_yaw_mrad": leg_yaw,
                "vo_valid_pct": 100.0 * float(np.mean(frames)) if frames else float("nan"),
                "stance_slip_mm": slip.take(a),
                "vo_camera_yaw_mrad": camera.error[a],
            }
        )
        valid[a] = []
    return rows


def run(map_name: str, seconds: float, every: float, options=None) -> list[dict[str, float | str]]:
    """One episode; a row per window and robot.

    Args:
        map_name: a map for ``cotransport_v1``.
        seconds: simulated time limit [s].
        every: window length [s].
        options: the policy's ``ScriptedPolicyOptions`` (None: the defaults).

    Returns:
        Rows with ``time`` [s], ``robot``, ``phase``, ``fused_xy_mm``, ``fused_yaw_mrad``,
        ``leg_forward_mm`` (leg odometry minus truth along the heading, this window),
        ``leg_lateral_mm``, ``leg_yaw_mrad`` (the same for the yaw [mrad]), ``vo_valid_pct``,
        ``stance_slip_mm`` (the stance feet's ground-truth slide along the heading during single
        supports, this window) and ``vo_camera_yaw_mrad`` (the visual odometry's camera heading
        minus the true camera's in its segment, at the last valid frame [mrad]).
    """
    from baseline.policy import ScriptedPolicy
    from envs import cotransport_v1
    from envs.maps.resolve import resolve_map
    from envs.se2 import inverse

    env = cotransport_v1.parallel_env(map=resolve_map(map_name), max_cycles=int(round(seconds * 100)))
    policy = ScriptedPolicy.for_env(env, options)
    obs, infos = env.reset(seed=0)
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    to_map = inverse(np.asarray(infos["r1"]["torso_pose"], dtype=float))
    ticks = max(1, int(round(every / policy.control_dt)))
    last: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    valid = {a: [] for a in AGENTS}
    rows: list[dict[str, float | str]] = []
    slip = _StanceSlip(env)
    camera = _CameraHeading(env)
    k = 0
    end = False
    while env.agents and not end:
        fresh = bool(obs["r1"].get("frame_fresh", 0))
        slip.update(policy)  # the state ``infos`` describes, with the support the controllers plan for it
        actions = policy.act(obs)  # the fused poses now estimate the state that ``infos`` describes
        camera.update(policy)
        if fresh:
            for a in AGENTS:
                valid[a].append(bool(policy.status.visual_valid.get(a, False)))
        k += 1
        if k % ticks == 0:
            rows += _window(policy, infos, to_map, last, valid, slip, camera)
        obs, _, terms, truncs, infos = env.step(actions)
        end = not infos or any(terms.values()) or any(truncs.values())
    if infos:
        end_cause = infos["r1"]["termination"] or "time limit"
        rows.append({"time": float(infos["r1"]["time"]), "robot": "-", "phase": end_cause})
    return rows


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--map", default="paper_5")
    p.add_argument("--seconds", type=float, default=40.0)
    p.add_argument("--every", type=float, default=5.0)
    add_policy_argument(p)
    args = p.parse_args()
    rows = run(args.map, args.seconds, args.every, policy_options(p, args))
    keys = ["time", "robot", "phase", "fused_xy_mm", "fused_yaw_mrad", "leg_forward_mm", "leg_lateral_mm",
            "leg_yaw_mrad", "vo_valid_pct", "stance_slip_mm", "vo_camera_yaw_mrad"]  # fmt: skip
    print_table(
        f"Localisation on {args.map} (scripted pipeline, seed 0; fused error in the map frame, leg odometry "
        f"error and stance feet's slide over each {args.every:g} s window, along the robot's heading)",
        [
            "t [s]",
            "robot",
            "phase",
            "fused xy [mm]",
            "fused yaw [mrad]",
            "leg fwd [mm]",
            "leg lat [mm]",
            "leg yaw [mrad]",
            "VO valid %",
            "stance slip [mm]",
            "VO cam yaw [mrad]",
        ],  # fmt: skip
        [[r.get(k, "") for k in keys] for r in rows],
    )
    run_info = {"map": args.map, "seconds": args.seconds, "every": args.every}
    run_info["policy_overrides"] = args.policy
    write_json(args.json, {**run_info, "rows": rows})


if __name__ == "__main__":
    main()
