"""Table 2 (and Table 5) of the paper in simulation: the visual feedback's static errors.

Robot 1 (the observer) stands still; its head camera took the reference image of robot 2 (the
observed) at the synchronised position. Robot 2 is then moved, as the paper moved it by hand, by
+-0.05 m in X, +-0.1 m in Y and +-0.17 rad in yaw (in its own frame) by setting its free joint, over
one second of frames, and held there. "Idle": it stands still at the displaced pose. "Moving": it
also sways as in walking (lateral +-15 mm at 1 Hz, vertical +-5 mm at 2 Hz, yaw +-0.02 rad) with
motion blur (three renders averaged over a 1/30 s exposure). Every frame gets Gaussian pixel noise
(sigma 2 grey levels) from a seeded generator.

Both estimators run on the same frames: the paper's homography (points on a plane at the median
reference depth, Eqs. 11-15) and PnP with each reference point at its own reference depth. Both
use the default tracking of ``VisualFeedbackOptions``: the paper's GFTT (quality 0.07, 5 px) and
pyramidal Lucas-Kanade, but from the reference image warped to the last valid estimate (PnP: each
robot pixel by its own reference depth; homography: one homography) with a one-level pyramid
(the full pyramid after a loss). The rendering is not anti-aliased, so the robot's markings are
slanted to the pixel grid (``envs.robot``): an edge along the rows or columns moves in whole
pixels.

Table 5 ("during a walk"), twice. (1) On the walking controller's pair walk on ``cotransport_v1``
(``baseline.locomotion.walking``, full dynamics): its configurations are recorded at 15 Hz and
robot 1's camera is rendered from them; if the pair falls, the last second before the fall is
dropped and the table says so. (2) A kinematic proxy that does not depend on the walking: both
robots walk kinematically (scripted torso poses along a straight line at 0.05 m/s with the sway above and
motion blur, robot 2 off the synchronised position by a slow sinusoidal error of +-3 cm in x and y
and +-0.05 rad in yaw) and the same figures are measured, plus the error against the true
displacement.

    python -m benchmarks.visual_feedback --json runs/visual_feedback.json
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from baseline.perception.images import pinhole_intrinsics
from baseline.perception.transforms import (
    MUJOCO_FROM_OPENCV,
    invert,
    make_transform,
    pose2d_from_transform,
    transform_from_pose2d,
)
from baseline.sync.mask import MaskBuilder, MaskOptions
from baseline.sync.visual_feedback import ReferencePlane, VisualFeedback, VisualFeedbackOptions
from benchmarks.common import parser, print_table, write_json
from envs.scene import SceneOptions, build_scene

WIDTH, HEIGHT = 320, 240
FPS = 15.0
PAPER_TABLE2 = {  # (condition, axis, commanded): (observed mean, std, unmatched %, rejected %)
    ("moving", "x", 0.05): (0.044, 1.49e-2, 1.2, 26.7),
    ("moving", "x", -0.05): (-0.051, 1.98e-2, 7.9, 24.0),
    ("moving", "y", 0.1): (0.098, 0.74e-2, 2.4, 18.8),
    ("moving", "y", -0.1): (-0.099, 0.46e-2, 4.9, 28.2),
    ("moving", "yaw", 0.17): (0.039, 0.10e-2, 9.8, 18.9),
    ("moving", "yaw", -0.17): (-0.026, 0.20e-2, 13.4, 26.7),
    ("idle", "x", 0.05): (0.041, 0.65e-2, 3.7, 20.2),
    ("idle", "x", -0.05): (-0.058, 0.23e-2, 4.9, 15.8),
    ("idle", "y", 0.1): (0.103, 0.14e-2, 12.2, 14.2),
    ("idle", "y", -0.1): (-0.100, 0.17e-2, 3.6, 26.6),
    ("idle", "yaw", 0.17): (0.372, 1.67e-2, 18.6, 19.3),
    # printed "0.224" for a -0.17 rad turn: the sign was most likely lost in print; the error
    # counted against it is the smaller reading, |0.224| - 0.17 = 0.054 rad
    ("idle", "yaw", -0.17): (-0.224, 2.46e-2, 6.0, 22.0),
}
PAPER_TABLE5 = {"unmatched_pct": (5.5, 4.3), "rejected_pct": (25.2, 6.4), "time_ms": (68.9, 10.5)}
AXES = {"x": 0, "y": 1, "yaw": 2}
WALK_SPEED = 0.05
"""Speed of the kinematic walk (Table 5 proxy) [m/s]."""


def camera_intrinsics(model: Any, camera: str, width: int, height: int) -> np.ndarray:
    """Pinhole intrinsics (OpenCV pixel-centre convention) of a MuJoCo camera."""
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    return pinhole_intrinsics(float(model.cam_fovy[cid]), width, height)


class Views:
    """Renders RGB, depth and segmentation of the scene's cameras (simulation side only)."""

    def __init__(self, model: Any, width: int = WIDTH, height: int = HEIGHT) -> None:
        self.model = model
        self.renderer = mujoco.Renderer(model, height, width)

    def rgb(self, data: Any, camera: str) -> np.ndarray:
        """RGB image (H, W, 3) uint8 of ``camera``."""
        self.renderer.update_scene(data, camera=camera)
        return self.renderer.render().copy()

    def depth(self, data: Any, camera: str) -> np.ndarray:
        """Planar depth (H, W) [m] of ``camera``."""
        self.renderer.enable_depth_rendering()
        try:
            self.renderer.update_scene(data, camera=camera)
            return self.renderer.render().copy()
        finally:
            self.renderer.disable_depth_rendering()

    def segmentation(self, data: Any, camera: str) -> np.ndarray:
        """Segmentation (H, W, 2) (object id, object type) of ``camera``."""
        self.renderer.enable_segmentation_rendering()
        try:
            self.renderer.update_scene(data, camera=camera)
            return self.renderer.render().copy()
        finally:
            self.renderer.disable_segmentation_rendering()

    def camera_pose(self, data: Any, camera: str) -> np.ndarray:
        """Pose (4 x 4) of the OpenCV frame of ``camera`` in the world."""
        cid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        T = make_transform(data.cam_xmat[cid].reshape(3, 3), data.cam_xpos[cid])
        return T @ MUJOCO_FROM_OPENCV

    def close(self) -> None:
        """Free the renderer."""
        self.renderer.close()


def body_pose(model: Any, data: Any, body: str) -> np.ndarray:
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    return make_transform(data.xmat[bid].reshape(3, 3), data.xpos[bid])


def set_root(data: Any, qadr: int, T: np.ndarray) -> None:
    """Writes a free joint's qpos (MuJoCo quaternion order w, x, y, z) from a 4 x 4 pose."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).ravel())
    data.qpos[qadr : qadr + 3] = T[:3, 3]
    data.qpos[qadr + 3 : qadr + 7] = quat


@dataclass
class Rig:
    """The scene, the observer's reference and the two visual feedback estimators."""

    scene: Any
    data: Any
    views: Views
    K: np.ndarray
    T_w_r1: np.ndarray
    T_w_r2: np.ndarray
    estimators: dict[str, VisualFeedback]


def build_rig(options: VisualFeedbackOptions | None = None, plane: str = "fronto") -> Rig:
    scene = build_scene(SceneOptions())
    model = scene.model
    data = mujoco.MjData(model)
    scene.reset(data)
    mujoco.mj_camlight(model, data)
    views = Views(model)
    cam = "r1/head_camera"
    K = camera_intrinsics(model, cam, WIDTH, HEIGHT)
    rgb, depth, seg = views.rgb(data, cam), views.depth(data, cam), views.segmentation(data, cam)
    ref = MaskBuilder(MaskOptions()).build(rgb, seg, scene.robot_geoms[1])
    T_w_r1 = body_pose(model, data, "r1/torso")
    T_w_r2 = body_pose(model, data, "r2/torso")
    C = invert(T_w_r1) @ views.camera_pose(data, cam)  # camera in r1's chest (kinematics)
    N = invert(T_w_r1) @ T_w_r2  # the synchronised position
    base = options if options is not None else VisualFeedbackOptions()
    if plane == "fronto":  # the paper: d, the median reference depth of the robot
        ref_plane = ReferencePlane.fronto_parallel(float(np.median(depth[ref.mask])))
    else:  # a plane fitted to the robot's reference depth
        v, u = np.nonzero(ref.mask)
        z = depth[v, u].astype(float)
        pts = np.column_stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z])
        ref_plane = ReferencePlane.fitted(pts)
    estimators = {}
    for name in ("homography", "pnp"):
        opts = VisualFeedbackOptions(**{**base.__dict__, "estimator": name})
        vf = VisualFeedback(ref, K, ref_plane, C, N, opts, depth)
        vf.calibrate(rgb)
        estimators[name] = vf
    return Rig(scene, data, views, K, T_w_r1, T_w_r2, estimators)


def pose_r2(rig: Rig, disp: np.ndarray, sway: np.ndarray) -> None:
    """Robot 2 at ``disp`` (x, y, yaw in its own frame) plus a sway (dy, dz, dyaw)."""
    data = rig.data
    data.qpos[:] = rig.scene.qpos_init
    T = rig.T_w_r2 @ transform_from_pose2d(disp)
    T = T @ make_transform(np.eye(3), np.array([0.0, sway[0], sway[1]]))
    T = T @ transform_from_pose2d((0.0, 0.0, sway[2]))
    set_root(data, rig.scene.root_qpos[1], T)
    mujoco.mj_kinematics(rig.scene.model, data)
    mujoco.mj_camlight(rig.scene.model, data)


def sway_at(t: float) -> np.ndarray:
    return np.array(
        [0.015 * np.sin(2 * np.pi * t), 0.005 * np.sin(4 * np.pi * t), 0.02 * np.sin(2 * np.pi * t)]
    )


def frame(rig: Rig, rng: np.random.Generator, noise: float = 2.0) -> np.ndarray:
    img = rig.views.rgb(rig.data, "r1/head_camera").astype(np.float32)
    img += rng.normal(0.0, noise, img.shape).astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


def blurred_frame(rig: Rig, rng: np.random.Generator, disp: np.ndarray, t: float) -> np.ndarray:
    acc = np.zeros((HEIGHT, WIDTH, 3), np.float32)
    for dt in (-1 / 90, 0.0, 1 / 90):
        pose_r2(rig, disp, sway_at(t + dt))
        acc += rig.views.rgb(rig.data, "r1/head_camera")
    img = acc / 3 + rng.normal(0.0, 2.0, acc.shape).astype(np.float32)
    pose_r2(rig, disp, sway_at(t))
    return np.clip(img, 0, 255).astype(np.uint8)


def run_case(
    rig: Rig, condition: str, axis: str, commanded: float, frames: int, rng: np.random.Generator
) -> dict[str, dict[str, Any]]:
    target = np.zeros(3)
    target[AXES[axis]] = commanded
    for vf in rig.estimators.values():
        vf.reset()
    rows: dict[str, list] = {name: [] for name in rig.estimators}
    ramp = int(FPS)
    for k in range(ramp + frames):
        t = k / FPS
        disp = target * min(1.0, (k + 1) / ramp)
        if condition == "moving":
            img = blurred_frame(rig, rng, disp, t)
        else:
            pose_r2(rig, disp, np.zeros(3))
            img = frame(rig, rng)
        for name, vf in rig.estimators.items():
            res = vf.update(img)
            if k >= ramp:
                rows[name].append(res)
    out = {}
    for name, results in rows.items():
        valid = [r for r in results if r.valid]
        obs = np.array([r.displacement[AXES[axis]] for r in valid]) if valid else np.array([np.nan])
        paper = PAPER_TABLE2[(condition, axis, commanded)]
        paper_error = (
            abs(abs(paper[0]) - abs(commanded))
            if axis == "yaw" and commanded < 0 and condition == "idle"
            else abs(paper[0] - commanded)
        )
        error = float(abs(np.mean(obs) - commanded))
        # The paper prints 3 decimals. Where its printed error is 0.000 (idle y -0.1: -0.100),
        # nothing can be strictly below it: an error that also rounds to 0.000 (< 0.5 mm) is the
        # best reachable at the paper's precision, and is reported as a tie, not as beating it.
        beats = error < paper_error
        out[name] = {
            "observed_mean": float(np.mean(obs)),
            "observed_std": float(np.std(obs)),
            "error": error,
            "paper_error": paper_error,
            "beats_paper": bool(beats),
            # the paper prints 3 decimals: an equal error at that precision is a tie
            "ties_paper": bool(not beats and round(error, 3) == round(paper_error, 3)),
            "unmatched_pct": 100 * float(np.mean([r.unmatched_ratio for r in results])),
            "rejected_pct": 100 * float(np.mean([r.rejected_ratio for r in results])),
            "valid_pct": 100 * len(valid) / len(results),
            "time_ms": 1e3 * float(np.mean([r.time_s for r in results])),
            "time_ms_p95": 1e3 * float(np.percentile([r.time_s for r in results], 95)),
        }
    return out


def _place_walk(rig: Rig, t: float) -> None:
    """Both robots at time ``t`` of the kinematic walk (robot 2 out of sync by a sine)."""
    model, data = rig.scene.model, rig.data
    err = np.array([0.03 * np.sin(0.5 * t), 0.03 * np.sin(0.3 * t + 1), 0.05 * np.sin(0.4 * t)])
    advance = transform_from_pose2d((WALK_SPEED * t, 0.0, 0.0))
    data.qpos[:] = rig.scene.qpos_init
    s1 = sway_at(t + 0.25)  # the observer sways too, half a step out of phase
    T1 = advance @ rig.T_w_r1 @ make_transform(np.eye(3), np.array([0, s1[0], s1[1]]))
    set_root(data, rig.scene.root_qpos[0], T1 @ transform_from_pose2d((0, 0, s1[2])))
    s2 = sway_at(t)
    T2 = advance @ rig.T_w_r2 @ transform_from_pose2d(err)
    T2 = T2 @ make_transform(np.eye(3), np.array([0, s2[0], s2[1]]))
    set_root(data, rig.scene.root_qpos[1], T2 @ transform_from_pose2d((0, 0, s2[2])))
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)


def run_walk(rig: Rig, frames: int, rng: np.random.Generator) -> dict[str, dict[str, Any]]:
    """Table 5 proxy: both robots walk forward kinematically, robot 2 out of sync by a sine.

    Each frame averages three renders over a 1/30 s exposure (motion blur) plus pixel noise.
    """
    rows: dict[str, list] = {name: [] for name in rig.estimators}
    truth = []
    model, data = rig.scene.model, rig.data
    for vf in rig.estimators.values():
        vf.reset()
    N = invert(rig.T_w_r1) @ rig.T_w_r2
    for k in range(frames):
        t = k / FPS
        acc = np.zeros((HEIGHT, WIDTH, 3), np.float32)
        for dt in (-1 / 90, 1 / 90, 0.0):  # the last one leaves the state at t
            _place_walk(rig, t + dt)
            acc += rig.views.rgb(data, "r1/head_camera")
        img = acc / 3 + rng.normal(0.0, 2.0, acc.shape).astype(np.float32)
        img = np.clip(img, 0, 255).astype(np.uint8)
        # true displacement of robot 2 from the synchronised position, in its nominal frame
        T_r1 = body_pose(model, data, "r1/torso")
        T_r2 = body_pose(model, data, "r2/torso")
        truth.append(pose2d_from_transform(invert(N) @ invert(T_r1) @ T_r2))
        for name, vf in rig.estimators.items():
            rows[name].append(vf.update(img))
    return _walk_figures(rows, np.array(truth))


@dataclass
class WalkRecording:
    """Joint configurations of a dynamic pair walk, sampled at the camera rate (simulation)."""

    times: np.ndarray
    qpos: np.ndarray
    fallen: bool
    termination: str
    odometry: dict[str, np.ndarray]


def record_pair_walk(straight: float, turn: float, max_time: float) -> WalkRecording:
    """Walk the pair (carrying the table) with the walking controller on ``cotransport_v1``.

    Keeps ``qpos`` and each robot's ``odometry`` observation at the camera rate; stops at a fall
    or at ``max_time`` [s] of simulated time.
    """
    from baseline.locomotion.robot_model import with_hand_loads
    from baseline.locomotion.trajectories import robot_pelvis_trajectory as robot_trajectory
    from baseline.locomotion.walking import WalkingController
    from benchmarks.walking import EnvRobots, pair_path
    from envs.robot import build_pinocchio_model

    sim = EnvRobots(2, None, table_mass=0.4)
    obs = sim.reset()
    pin_model = with_hand_loads(build_pinocchio_model(), 0.1)
    ctrls = {a: WalkingController(model=pin_model) for a in sim.agents}
    times, centre = pair_path(straight, turn)
    for i, a in enumerate(sim.agents):
        ctrls[a].reset(obs[a])
        ctrls[a].set_trajectory(*robot_trajectory(times, centre, i))
    t_end = min(max(c.timeline.end_time for c in ctrls.values()) + 1.0, max_time)
    rec_t, rec_q, odo = [], [], {a: [] for a in sim.agents}
    t, next_frame, fallen = 0.0, 0.0, False
    while t < t_end and sim.env.agents:
        if t >= next_frame - 1e-9:
            rec_t.append(t)
            rec_q.append(sim.data.qpos.copy())
            for a in sim.agents:
                odo[a].append(np.asarray(obs[a]["odometry"], dtype=float).copy())
            next_frame += 1.0 / FPS
        obs = sim.step({a: ctrls[a].step(obs[a]).action for a in sim.agents})
        t = ctrls["r1"].time
        if sim.fallen(0) or sim.fallen(1):
            fallen = True
            break
    sim.env.close()
    return WalkRecording(
        np.array(rec_t), np.array(rec_q), fallen, sim.termination,
        {a: np.array(v) for a, v in odo.items()},
    )  # fmt: skip


def run_recorded_walk(
    rig: Rig, walk: WalkRecording, rng: np.random.Generator, drop_last_s: float = 1.0
) -> dict[str, dict[str, Any]]:
    """Table 5 on a dynamic walk: replay its configurations, render robot 1's camera."""
    model, data = rig.scene.model, rig.data
    end = walk.times[-1] - (drop_last_s if walk.fallen else 0.0)
    keep = np.flatnonzero(walk.times <= end)
    rows: dict[str, list] = {name: [] for name in rig.estimators}
    truth = []
    N = invert(rig.T_w_r1) @ rig.T_w_r2
    for vf in rig.estimators.values():
        vf.reset()
    for k in keep:
        if walk.qpos.shape[1] != model.nq:
            raise ValueError(f"recorded qpos has {walk.qpos.shape[1]} values, the rig's model {model.nq}")
        data.qpos[:] = walk.qpos[k]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        img = frame(rig, rng)
        T_r1 = body_pose(model, data, "r1/torso")
        T_r2 = body_pose(model, data, "r2/torso")
        truth.append(pose2d_from_transform(invert(N) @ invert(T_r1) @ T_r2))
        # the camera in robot 1's chest now: the head joints moved (forward kinematics)
        C_now = invert(T_r1) @ rig.views.camera_pose(data, "r1/head_camera")
        for name, vf in rig.estimators.items():
            rows[name].append(vf.update(img, C_now))
    return _walk_figures(rows, np.array(truth))


def _walk_figures(rows: dict[str, list], truth_arr: np.ndarray) -> dict[str, dict[str, Any]]:
    out = {}
    for name, results in rows.items():
        valid = np.array([r.valid for r in results])
        est = np.array([r.displacement for r in results])
        diff = est[valid] - truth_arr[valid]
        out[name] = {
            "frames": len(results),
            "unmatched_pct": 100 * float(np.mean([r.unmatched_ratio for r in results])),
            "unmatched_pct_std": 100 * float(np.std([r.unmatched_ratio for r in results])),
            "rejected_pct": 100 * float(np.mean([r.rejected_ratio for r in results])),
            "rejected_pct_std": 100 * float(np.std([r.rejected_ratio for r in results])),
            "valid_pct": 100 * float(valid.mean()),
            "error_mean": diff.mean(axis=0).tolist() if len(diff) else None,
            "error_std": diff.std(axis=0).tolist() if len(diff) else None,
            "truth_std": truth_arr.std(axis=0).tolist(),
            "time_ms": 1e3 * float(np.mean([r.time_s for r in results])),
            "time_ms_std": 1e3 * float(np.std([r.time_s for r in results])),
        }
    return out


def main() -> None:  # long: a CLI read top to bottom
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=30, help="measured frames per case")
    p.add_argument("--walk-frames", type=int, default=150, help="frames of the walk (Table 5)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--dynamic-walk", type=float, default=1.0,
        help="metres of the walking controller's pair walk for Table 5 (0: skip it)",
    )  # fmt: skip
    args = p.parse_args()
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    dynamic: dict[str, Any] | None = None
    if args.dynamic_walk > 0:
        rec = record_pair_walk(args.dynamic_walk, 0.0, max_time=args.dynamic_walk / 0.05 + 5.0)
        dynamic = {"recorded_s": float(rec.times[-1]), "fallen": rec.fallen,
                   "termination": rec.termination}  # fmt: skip
    rig = build_rig()
    n_feat = {name: vf.n_features for name, vf in rig.estimators.items()}
    table2: dict[str, list] = {name: [] for name in rig.estimators}
    for condition, axis, commanded in PAPER_TABLE2:
        case = run_case(rig, condition, axis, commanded, args.frames, rng)
        for name, row in case.items():
            table2[name].append({"condition": condition, "axis": axis, "commanded": commanded, **row})
    walk = run_walk(rig, args.walk_frames, rng)
    if dynamic is not None:
        dynamic["figures"] = run_recorded_walk(rig, rec, rng)
    rig.views.close()
    for name, rows in table2.items():
        print_table(
            f"Table 2 in simulation, estimator {name!r} ({n_feat[name]} features; paper: 41)",
            [
                "case",
                "cmd",
                "observed",
                "std",
                "error",
                "paper err",
                "beats",
                "unmatch %",
                "reject %",
                "valid %",
                "ms/frame",
            ],
            [
                [
                    f"{r['condition']} {r['axis']}",
                    r["commanded"],
                    r["observed_mean"],
                    r["observed_std"],
                    r["error"],
                    r["paper_error"],
                    "yes" if r["beats_paper"] else ("tie" if r["ties_paper"] else "NO"),
                    r["unmatched_pct"],
                    r["rejected_pct"],
                    r["valid_pct"],
                    r["time_ms"],
                ]
                for r in rows
            ],
        )
    print_table(
        "Table 5 proxy (kinematic walk, robot 2 out of sync; paper: 5.5 +- 4.3 % unmatched, "
        "25.2 +- 6.4 % rejected, 68.9 +- 10.5 ms)",
        ["estimator", "unmatch %", "+-", "reject %", "+-", "valid %", "err x", "err y",
         "err yaw", "std x", "std y", "std yaw", "ms", "+-"],
        [
            [name, w["unmatched_pct"], w["unmatched_pct_std"], w["rejected_pct"],
             w["rejected_pct_std"], w["valid_pct"], *(w["error_mean"] or [np.nan] * 3),
             *(w["error_std"] or [np.nan] * 3), w["time_ms"], w["time_ms_std"]]
            for name, w in walk.items()
        ],
    )  # fmt: skip
    if dynamic is not None:
        outcome = (
            f"FELL at {dynamic['recorded_s']:.1f} s, last second dropped"
            if dynamic["fallen"]
            else f"{dynamic['recorded_s']:.1f} s, no fall"
        )
        print_table(
            f"Table 5 on the walking controller's pair walk ({args.dynamic_walk} m planned; "
            f"{outcome})",
            ["estimator", "frames", "unmatch %", "+-", "reject %", "+-", "valid %", "err x",
             "err y", "err yaw", "std x", "std y", "std yaw", "ms", "+-"],
            [
                [name, w["frames"], w["unmatched_pct"], w["unmatched_pct_std"],
                 w["rejected_pct"], w["rejected_pct_std"], w["valid_pct"],
                 *(w["error_mean"] or [np.nan] * 3), *(w["error_std"] or [np.nan] * 3),
                 w["time_ms"], w["time_ms_std"]]
                for name, w in dynamic["figures"].items()
            ],
        )  # fmt: skip
    summary = {
        name: {
            "rows_beating_paper": int(sum(r["beats_paper"] for r in rows)),
            "rows_tying_paper": int(sum(r["ties_paper"] for r in rows)),
            "rows": len(rows),
            "max_time_ms": float(max(r["time_ms"] for r in rows)),
            "mean_time_ms": float(np.mean([r["time_ms"] for r in rows])),
            "max_time_ms_p95": float(max(r["time_ms_p95"] for r in rows)),
        }
        for name, rows in table2.items()
    }
    print(
        "beats: error strictly below the paper's (errors from its printed 3-decimal means); tie: equal "
        "at its 3 printed decimals (where the paper's error prints as 0.000, idle y -0.1, "
        "a tie is the best possible)"
    )
    for name, s in summary.items():
        print(
            f"{name}: {s['rows_beating_paper']}/{s['rows']} rows below the paper's error "
            f"({s['rows_tying_paper']} equal at its 3 printed decimals); "
            f"{s['mean_time_ms']:.2f} ms/frame on average, slowest case {s['max_time_ms']:.2f} "
            f"ms, worst 95th percentile {s['max_time_ms_p95']:.2f} ms (goal 5 ms)"
        )
    write_json(args.json, {
        "image_size": [WIDTH, HEIGHT], "features": n_feat, "table2": table2,
        "table5_kinematic_walk": walk, "summary": summary, "paper_table5": PAPER_TABLE5,
        "table5_dynamic_walk": dynamic, "wall_s": time.perf_counter() - t0,
    })  # fmt: skip


if __name__ == "__main__":
    main()
