"""Visual odometry and odometry fusion (Sec. 3.2) in simulation.

Two walks. (1) Kinematic, for a longer path with a turn and a plain-floor twin: both robots
and the table follow a scripted path (1.2 m straight, then a 0.9 m arc of radius 1.5 m, at
0.05 m/s) by setting their free joints, each torso swaying as in walking (lateral +-15 mm at 1 Hz,
vertical +-5 mm at 2 Hz, yaw +-0.02 rad). The head cameras render RGB-D at 15 Hz. The encoder
odometry is a drift model of the firmware's leg odometry (scale error +4 %, yaw drift 0.05 rad/m,
and a seeded random walk), since legs that do not step give no leg odometry. (2) The walking
controller's full-dynamics pair walk on ``cotransport_v1`` (1 m straight by default), recorded at
15 Hz and replayed for rendering, with the env's own leg odometry as the encoder odometry and the
camera's pose from the head kinematics; on it, the reflection error (Eqs. 8-10) computed from the
hands' kinematics and the fused (or encoder) odometry is compared with the same from ground truth.

Figures: the visual odometry's drift per metre on the textured floor, its loss rate on the plain
floor (a 0.5 m stretch), and the fused pose error with and without visual loss windows (3 s lost
out of every 10 s), against the encoder odometry alone. Pixels of the partner robot and the table
are hidden from the visual odometry by a geometric mask from the nominal relative position.

    python -m benchmarks.odometry --json runs/odometry.json
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from baseline.perception.fusion import OdometryFusion
from baseline.perception.mapping import footprint_pixel_mask, pair_footprints
from baseline.perception.transforms import (
    Pose2D,
    compose2d,
    invert,
    invert2d,
    make_transform,
    pose2d_from_transform,
    transform_from_pose2d,
    wrap_angle,
)
from baseline.perception.visual_odometry import (
    VisualOdometry,
    VisualOdometryOptions,
    VisualOdometryResult,
)
from baseline.sync.reflection import GraspOffsets, HandPoses, Reflection
from benchmarks.common import parser, print_table, write_json
from benchmarks.visual_feedback import (
    FPS,
    Views,
    body_pose,
    camera_intrinsics,
    record_pair_walk,
    set_root,
    sway_at,
)
from envs.geometry import PELVIS_TO_TABLE_CENTRE
from envs.scene import SceneOptions, build_scene

SPEED = 0.05
"""Walking speed of the pair [m/s]."""
STRAIGHT = 1.2
"""Straight part of the path [m]."""
ARC_RADIUS = 1.5
"""Radius of the arc [m]."""
ARC_LENGTH = 0.9
"""Length of the arc [m]."""
CAMERAS = ("r1/head_camera", "r2/head_camera")


def path_pose(s: float) -> Pose2D:
    """Pose of the pair (table centre) after ``s`` metres along the path, from the start."""
    if s <= STRAIGHT:
        return Pose2D(s, 0.0, 0.0)
    a = min(s - STRAIGHT, ARC_LENGTH) / ARC_RADIUS
    return Pose2D(STRAIGHT + ARC_RADIUS * np.sin(a), ARC_RADIUS * (1 - np.cos(a)), a)


@dataclass
class Walk:
    """The scene and what the kinematic walk needs (simulation side)."""

    scene: Any
    data: Any
    views: Views
    K: np.ndarray
    torso0: list[np.ndarray]  # torso poses at the start (world)
    table0: np.ndarray
    cam_in_chest: list[np.ndarray]  # OpenCV camera in each chest frame (kinematics)
    chest_height: float

    def place(self, s: float, t: float) -> list[np.ndarray]:
        """Put the pair at ``s`` [m] along the path at time ``t`` [s]; returns torso poses."""
        model, data = self.scene.model, self.data
        data.qpos[:] = self.scene.qpos_init
        P = transform_from_pose2d(path_pose(s))
        torsos = []
        for i, phase in enumerate((0.0, 0.25)):
            sw = sway_at(t + phase)
            T = P @ self.torso0[i] @ make_transform(np.eye(3), np.array([0.0, sw[0], sw[1]]))
            T = T @ transform_from_pose2d((0.0, 0.0, sw[2]))
            set_root(data, self.scene.root_qpos[i], T)
            torsos.append(T)
        set_root(data, self.scene.table_qpos, P @ self.table0)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        return torsos


def build_walk(floor: str, obstacles: tuple = ()) -> Walk:
    scene = build_scene(SceneOptions(floor=floor, obstacles=obstacles))
    model = scene.model
    data = mujoco.MjData(model)
    scene.reset(data)
    views = Views(model)
    K = camera_intrinsics(model, CAMERAS[0], 320, 240)
    torso0 = [body_pose(model, data, f"r{i}/torso") for i in (1, 2)]
    table0 = body_pose(model, data, "table")
    cams = [invert(torso0[i]) @ views.camera_pose(data, c) for i, c in enumerate(CAMERAS)]
    return Walk(scene, data, views, K, torso0, table0, cams, float(torso0[0][2, 3]))


class EncoderDrift:
    """A drift model of leg odometry: scale and yaw-rate bias plus a seeded random walk."""

    def __init__(self, start: Pose2D, rng: np.random.Generator) -> None:
        self.pose = Pose2D(0.0, 0.0, 0.0)
        self._last = start
        self._rng = rng

    def step(self, truth: Pose2D) -> Pose2D:
        """Odometry pose after the robot moved to ``truth`` (in the encoder frame)."""
        d = compose2d(invert2d(self._last), truth)
        dist = float(np.hypot(d[0], d[1]))
        noise = self._rng.normal(0.0, 0.002, 3) * np.sqrt(max(dist, 1e-6) / 0.01)
        inc = (1.04 * d[0] + noise[0], 1.04 * d[1] + noise[1], d[2] + 0.05 * dist + noise[2] * 0.5)
        self.pose = compose2d(self.pose, inc)
        self._last = truth
        return self.pose


def ground_truth_chest(torso: np.ndarray) -> Pose2D:
    return pose2d_from_transform(torso)


def nominal_chest(walk: Walk, i: int, s: float) -> Pose2D:
    """Torso pose without the sway (what a footstep plan intends)."""
    return pose2d_from_transform(transform_from_pose2d(path_pose(s)) @ walk.torso0[i])


def vo_masks(walk: Walk) -> list[Any]:
    """Per robot, a function depth -> mask that hides the partner and the table."""
    n = invert(walk.torso0[0]) @ walk.torso0[1]
    partner = pose2d_from_transform(n)
    fps = pair_footprints((0.0, 0.0, 0.0), partner)
    masks = []
    for i in range(2):
        cam_in_ground = make_transform(np.eye(3), np.array([0, 0, walk.chest_height]))
        cam_in_ground = cam_in_ground @ walk.cam_in_chest[i]
        masks.append(lambda depth, c=cam_in_ground: footprint_pixel_mask(depth, walk.K, c, fps, 0.02))
    return masks


def run(
    walk: Walk,
    frames: int,
    rng: np.random.Generator,
    loss_windows: bool,
    vo_options: VisualOdometryOptions | None = None,
) -> dict[str, Any]:  # long: one measurement, top to bottom
    """One kinematic walk: VO for both robots, fusion with and without loss windows."""
    masks = vo_masks(walk)
    vos = [VisualOdometry(walk.K, vo_options) for _ in range(2)]
    starts = [ground_truth_chest(T) for T in walk.torso0]
    enc = [EncoderDrift(starts[i], rng) for i in range(2)]
    fusions = {"fused": [OdometryFusion(starts[i]) for i in range(2)]}
    if loss_windows:
        fusions["fused_with_losses"] = [OdometryFusion(starts[i]) for i in range(2)]
    err: dict[str, list[list[float]]] = {k: [[], []] for k in (*fusions, "encoder", "vo")}
    yaw_err: dict[str, list[list[float]]] = {k: [[], []] for k in err}
    valid = [[], []]
    vo_dist = [0.0, 0.0]
    vo_alive = [True, True]
    vo_time: list[float] = []
    anchor = [transform_from_pose2d(starts[i]) @ walk.cam_in_chest[i] for i in range(2)]
    for k in range(frames):
        t = k / FPS
        s = min(SPEED * t, STRAIGHT + ARC_LENGTH)
        torsos = walk.place(s, t)
        for i, cam in enumerate(CAMERAS):
            truth = ground_truth_chest(torsos[i])
            rgb = walk.views.rgb(walk.data, cam)
            depth = walk.views.depth(walk.data, cam)
            t_vo = time.perf_counter()
            res = vos[i].update(rgb, depth, masks[i](depth))
            vo_time.append(time.perf_counter() - t_vo)
            valid[i].append(res.valid)
            e = enc[i].step(nominal_chest(walk, i, s))
            enc_world = compose2d(starts[i], e)
            _record(err, yaw_err, "encoder", i, enc_world, truth)
            if vo_alive[i] and res.valid and res.segment == 0:
                vo_pose = pose2d_from_transform(anchor[i] @ res.pose @ invert(walk.cam_in_chest[i]))
                _record(err, yaw_err, "vo", i, vo_pose, truth)
                vo_dist[i] = s  # along the nominal path (the sway is not distance walked)
            else:
                vo_alive[i] = False
            for name, fs in fusions.items():
                lost = name == "fused_with_losses" and (t % 10.0) >= 7.0
                vis = _invalid(res) if lost else res
                out = fs[i].update(e, vis, walk.cam_in_chest[i])
                _record(err, yaw_err, name, i, out.pose, truth)
    result: dict[str, Any] = {
        "frames": frames,
        "vo_ms_per_frame": 1e3 * float(np.mean(vo_time)),
        "distance_m": min(SPEED * frames / FPS, STRAIGHT + ARC_LENGTH),
    }
    for i in range(2):
        r = f"r{i + 1}"
        result[r] = {
            "vo_valid_pct": 100 * float(np.mean(valid[i])),
            "vo_loss_pct": 100 * (1 - float(np.mean(valid[i]))),
        }
        if err["vo"][i]:
            d = max(vo_dist[i], 1e-9)
            result[r]["vo_segment0_distance_m"] = vo_dist[i]
            result[r]["vo_drift_pct_per_m"] = 100 * err["vo"][i][-1] / d
            result[r]["vo_max_error_m"] = float(np.max(err["vo"][i]))
            result[r]["vo_yaw_drift_rad_per_m"] = abs(yaw_err["vo"][i][-1]) / d
        for name in (*fusions, "encoder"):
            e_arr = np.array(err[name][i])
            result[r][name] = {
                "rms_m": float(np.sqrt(np.mean(e_arr**2))),
                "max_m": float(e_arr.max()),
                "final_m": float(e_arr[-1]),
                "final_yaw_rad": float(yaw_err[name][i][-1]),
            }
    return result


def _record(err: dict, yaw_err: dict, name: str, i: int, est: Pose2D, truth: Pose2D) -> None:
    err[name][i].append(float(np.hypot(est[0] - truth[0], est[1] - truth[1])))
    yaw_err[name][i].append(wrap_angle(est[2] - truth[2]))


def _invalid(res: VisualOdometryResult) -> VisualOdometryResult:
    return VisualOdometryResult(False, res.pose, res.segment, 0, 0, False, "forced loss")


def run_dynamic(
    walk: Walk, rec: Any, loss_windows: bool = True, vo_options: VisualOdometryOptions | None = None
) -> dict[str, Any]:  # long: one measurement, top to bottom
    """The walking controller's pair walk (recorded qpos) with the env's leg odometry.

    Both cameras are rendered from the recorded configurations; the camera's pose in the chest
    comes from the kinematics each frame (the head moves); the encoder odometry is the env's
    ``odometry`` observation (firmware-style leg odometry, it drifts).
    """
    model, data = walk.scene.model, walk.data
    n = invert(walk.torso0[0]) @ walk.torso0[1]
    fps = pair_footprints((0.0, 0.0, 0.0), pose2d_from_transform(n))
    vos = [VisualOdometry(walk.K, vo_options) for _ in range(2)]
    starts = [ground_truth_chest(T) for T in walk.torso0]
    names = ["fused", "fused_with_losses"] if loss_windows else ["fused"]
    fusions = {k: [OdometryFusion(starts[i]) for i in range(2)] for k in names}
    err: dict[str, list[list[float]]] = {k: [[], []] for k in (*names, "encoder", "vo")}
    yaw_err: dict[str, list[list[float]]] = {k: [[], []] for k in err}
    valid: list[list[bool]] = [[], []]
    vo_alive = [True, True]
    dist = [0.0, 0.0]
    anchor = [walk.torso0[i] @ walk.cam_in_chest[i] for i in range(2)]
    data.qpos[:] = walk.scene.qpos_init
    mujoco.mj_kinematics(model, data)
    grasps = [GraspOffsets.from_configuration(hand_poses(model, data, i), _object_in_robot(
        hand_poses(model, data, i), i)) for i in range(2)]  # fmt: skip
    reflections = [Reflection(grasps[0], grasps[1]), Reflection(grasps[1], grasps[0])]
    sync: dict[str, list[list[np.ndarray]]] = {k: [[], []] for k in ("truth", "fused", "encoder")}
    for k, t in enumerate(rec.times):
        data.qpos[:] = rec.qpos[k]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        poses: dict[str, list[Any]] = {"truth": [], "fused": [], "encoder": []}
        for i, cam in enumerate(CAMERAS):
            torso = body_pose(model, data, f"r{i + 1}/torso")
            truth = ground_truth_chest(torso)
            C_now = invert(torso) @ walk.views.camera_pose(data, cam)  # head kinematics
            depth = walk.views.depth(data, cam)
            lift = make_transform(np.eye(3), np.array([0.0, 0.0, float(torso[2, 3])]))
            mask = footprint_pixel_mask(depth, walk.K, lift @ C_now, fps, 0.02)
            res = vos[i].update(walk.views.rgb(data, cam), depth, mask)
            valid[i].append(res.valid)
            enc = rec.odometry[f"r{i + 1}"][k]
            _record(err, yaw_err, "encoder", i, compose2d(starts[i], enc), truth)
            if vo_alive[i] and res.valid and res.segment == 0:
                est = pose2d_from_transform(anchor[i] @ res.pose @ invert(C_now))
                _record(err, yaw_err, "vo", i, est, truth)
                # net distance from the start (a straight walk; the sway is not distance walked)
                dist[i] = float(np.hypot(truth[0] - starts[i][0], truth[1] - starts[i][1]))
            else:
                vo_alive[i] = False
            for name, fs in fusions.items():
                lost = name == "fused_with_losses" and (t % 10.0) >= 7.0
                out = fs[i].update(enc, _invalid(res) if lost else res, C_now)
                _record(err, yaw_err, name, i, out.pose, truth)
                if name == "fused":
                    poses["fused"].append(out.pose)
            poses["truth"].append(truth)
            poses["encoder"].append(compose2d(starts[i], enc))
        hands = [hand_poses(model, data, i) for i in range(2)]
        for src, pp in poses.items():
            for i in range(2):
                j = 1 - i
                e = reflections[i].update(hands[i], hands[j], pp[i], pp[j]).error
                sync[src][i].append(np.array(e))
    result: dict[str, Any] = {"frames": len(rec.times), "recorded_s": float(rec.times[-1]),
                              "fallen": bool(rec.fallen)}  # fmt: skip
    for i in range(2):
        r = f"r{i + 1}"
        result[r] = {"vo_valid_pct": 100 * float(np.mean(valid[i])),
                     "vo_segment0_distance_m": dist[i]}  # fmt: skip
        if err["vo"][i] and dist[i] > 0.05:
            result[r]["vo_drift_pct_per_m"] = 100 * err["vo"][i][-1] / dist[i]
            result[r]["vo_yaw_drift_rad_per_m"] = abs(yaw_err["vo"][i][-1]) / dist[i]
        for name in (*names, "encoder"):
            e_arr = np.array(err[name][i])
            result[r][name] = {
                "rms_m": float(np.sqrt(np.mean(e_arr**2))),
                "max_m": float(e_arr.max()),
                "final_m": float(e_arr[-1]),
                "final_yaw_rad": float(yaw_err[name][i][-1]),
            }
        true_sync = np.array(sync["truth"][i])
        result[r]["reflection"] = {
            "true_error_mean": true_sync.mean(axis=0).tolist(),
            "true_error_std": true_sync.std(axis=0).tolist(),
            **{
                f"{src}_estimate_error_mean": (np.array(sync[src][i]) - true_sync).mean(0).tolist()
                for src in ("fused", "encoder")
            },
            **{
                f"{src}_estimate_error_std": (np.array(sync[src][i]) - true_sync).std(0).tolist()
                for src in ("fused", "encoder")
            },
        }
    return result


def hand_poses(model: Any, data: Any, i: int) -> HandPoses:
    """Robot ``i``'s grasp sites in its chest (torso) frame: forward kinematics of the joints."""
    torso_inv = invert(body_pose(model, data, f"r{i + 1}/torso"))
    out = []
    for side in ("l", "r"):
        site = model.site(f"r{i + 1}/{side}_grasp").id
        T = make_transform(data.site_xmat[site].reshape(3, 3), data.site_xpos[site])
        out.append(torso_inv @ T)
    return HandPoses(*out)


def _object_in_robot(hands: HandPoses, i: int) -> np.ndarray:
    """The table centre in robot ``i``'s chest frame at the nominal grasp (shared geometry)."""
    z = 0.5 * (hands.left[2, 3] + hands.right[2, 3])
    T = transform_from_pose2d((PELVIS_TO_TABLE_CENTRE, 0.0, 0.0 if i == 0 else np.pi))
    T[2, 3] = z
    return T


def _vo_options(p: Any, pairs: list[str]) -> VisualOdometryOptions:
    """``VisualOdometryOptions`` with ``--vo KEY=VALUE`` overrides; a bad one exits naming the fields.

    Read as ``--policy`` reads a stage's fields (``baseline.policy.override_pairs``).
    """
    from baseline.errors import OptionsError
    from baseline.policy import override_pairs

    try:
        return override_pairs(VisualOdometryOptions(), pairs)
    except OptionsError as exc:
        p.error(f"--vo: {exc}")


def main() -> None:  # long: a CLI read top to bottom
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=int((STRAIGHT + ARC_LENGTH) / SPEED * FPS))
    p.add_argument("--plain-frames", type=int, default=150)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--dynamic-walk", type=float, default=1.0,
        help="metres of the walking controller's pair walk (0: skip it)",
    )  # fmt: skip
    p.add_argument(
        "--vo", action="append", default=[], metavar="KEY=VALUE",
        help="override a VisualOdometryOptions field (repeatable), e.g. --vo keep_landmarks=true "
        "--vo lk_backward_px=2",
    )  # fmt: skip
    args = p.parse_args()
    vo_options = _vo_options(p, args.vo)
    t0 = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    walk = build_walk("textured")
    textured = run(walk, args.frames, rng, loss_windows=True, vo_options=vo_options)
    walk.views.close()
    walk = build_walk("plain")
    plain = run(walk, args.plain_frames, rng, loss_windows=False, vo_options=vo_options)
    walk.views.close()
    dynamic = None
    if args.dynamic_walk > 0:
        rec = record_pair_walk(args.dynamic_walk, 0.0, max_time=args.dynamic_walk / 0.05 + 5.0)
        walk = build_walk("textured")
        dynamic = run_dynamic(walk, rec, vo_options=vo_options)
        walk.views.close()
    rows = []
    for r in ("r1", "r2"):
        x = textured[r]
        rows.append([r, x["vo_valid_pct"], x.get("vo_segment0_distance_m", 0.0),
                     x.get("vo_drift_pct_per_m", np.nan), x.get("vo_yaw_drift_rad_per_m", np.nan),
                     plain[r]["vo_loss_pct"]])  # fmt: skip
    print_table(
        f"Visual odometry, kinematic walk of {textured['distance_m']:.2f} m",
        ["robot", "valid % (textured)", "tracked m", "drift %/m", "yaw drift rad/m",
         "loss % (plain floor)"],
        rows,
    )  # fmt: skip
    rows = []
    for r in ("r1", "r2"):
        for name in ("encoder", "fused", "fused_with_losses"):
            x = textured[r][name]
            rows.append([r, name, x["rms_m"], x["max_m"], x["final_m"], x["final_yaw_rad"]])
        x = plain[r]["fused"]
        rows.append([r, "fused (plain floor)", x["rms_m"], x["max_m"], x["final_m"],
                     x["final_yaw_rad"]])  # fmt: skip
    print(f"visual odometry: {textured['vo_ms_per_frame']:.2f} ms per frame (mask included)")
    print_table(
        "Pose error against ground truth (textured floor unless noted)",
        ["robot", "odometry", "rms m", "max m", "final m", "final yaw rad"],
        rows,
    )
    if dynamic is not None:
        rows = []
        for r in ("r1", "r2"):
            x = dynamic[r]
            for name in ("encoder", "fused", "fused_with_losses"):
                y = x[name]
                rows.append([r, name, x["vo_valid_pct"], x.get("vo_drift_pct_per_m", np.nan),
                             y["rms_m"], y["max_m"], y["final_m"], y["final_yaw_rad"]])  # fmt: skip
        outcome = "FELL" if dynamic["fallen"] else "no fall"
        print_table(
            f"Walking controller's pair walk ({args.dynamic_walk} m planned, "
            f"{dynamic['recorded_s']:.1f} s, {outcome}); encoder = the env's leg odometry",
            ["robot", "odometry", "VO valid %", "VO drift %/m", "rms m", "max m", "final m",
             "final yaw rad"],
            rows,
        )  # fmt: skip
    if dynamic is not None:
        rows = []
        for r in ("r1", "r2"):
            x = dynamic[r]["reflection"]
            rows.append([r, "true error (mean)", *x["true_error_mean"]])
            rows.append([r, "true error (std)", *x["true_error_std"]])
            for src in ("fused", "encoder"):
                rows.append([r, f"{src} - true (mean)", *x[f"{src}_estimate_error_mean"]])
                rows.append([r, f"{src} - true (std)", *x[f"{src}_estimate_error_std"]])
        print_table(
            "Reflection (Eqs. 8-10) on the pair walk: the error robot i should travel, from the "
            "hands' kinematics and the fused or encoder odometry, against the same from ground truth",
            ["robot", "quantity", "x m", "y m", "yaw rad"],
            rows,
        )
    write_json(args.json, {
        "textured": textured, "plain": plain, "dynamic_walk": dynamic, "kinematic_walk": True,
        "vo_overrides": args.vo,
        "encoder_model": "scale +4 %, yaw drift 0.05 rad/m, random walk (seeded)",
        "wall_s": time.perf_counter() - t0,
    })  # fmt: skip


if __name__ == "__main__":
    main()
