"""Visual odometry replayed on recorded frames: option variants in seconds, against the true camera.

    python -m benchmarks.vo_replay [--json PATH] [--map paper_1] [--seconds 60]
        [--frames runs/vo_frames.npz] [--variant KEY=VALUE,KEY=VALUE ...]

Records, once, what both robots' visual odometry gets during one scripted-pipeline episode (seed 0,
cameras on, the policy's default options): each frame's grey image, depth and feature mask as the
policy hands them to ``VisualOdometry.update``, with the true head-camera pose of that instant. The
recording is saved to ``--frames`` (compressed, about 5 MB per simulated second) and read again on
the next run with the same map and length. Then it replays the odometry open-loop on the frames,
once with the pipeline's options (``default_stage_options("visual_odometry")``; this replay gives
the online odometry's poses bit for bit) and once per ``--variant`` (fields of
``VisualOdometryOptions`` over the pipeline's, read as ``--policy`` reads them), and prints per
variant and robot: valid frames, keyframes and segments (restarts after a loss), milliseconds of
``update`` per frame (one core), and the camera's heading and position error against the truth
(each segment aligned with the true camera at its first frame; max over the frames and at the last
valid frame), with the true camera's distance from its first frame to its last. Open-loop: a
variant's poses do not steer the robots, so the frames are the same for every variant.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import parser, print_table, use_one_core, write_json

AGENTS = ("r1", "r2")


@dataclasses.dataclass
class Recording:
    """One robot's visual-odometry inputs over an episode, with the true camera poses.

    Attributes:
        grey: (N, H, W) uint8 images.
        depth: (N, H, W) float32 planar depth [m] (as the policy passes it).
        mask: (N, H, W) bool, True where features may be taken.
        truth: (N, 4, 4) true OpenCV camera poses in the world.
        time: (N,) simulated time of each frame [s].
        online: (N, 4, 4) the online odometry's poses (its segment's frame).
        online_valid: (N,) bool, the online odometry's validity.
    """

    grey: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    truth: np.ndarray
    time: np.ndarray
    online: np.ndarray
    online_valid: np.ndarray


def record(map_name: str, seconds: float) -> tuple[dict[str, Recording], np.ndarray]:
    """Runs one scripted-pipeline episode and records both robots' visual-odometry inputs.

    Args:
        map_name: a map for ``cotransport_v1``.
        seconds: simulated time limit [s].

    Returns:
        ``({agent: Recording}, K)`` with the camera intrinsics K (3 x 3) [px].
    """
    from baseline.perception.images import to_grey
    from baseline.perception.visual_odometry import VisualOdometry
    from baseline.policy import ScriptedPolicy
    from benchmarks.localisation import _CameraHeading
    from envs import cotransport_v1
    from envs.maps.resolve import resolve_map

    env = cotransport_v1.parallel_env(map=resolve_map(map_name), max_cycles=int(round(seconds * 100)))
    policy = ScriptedPolicy.for_env(env)
    camera = _CameraHeading(env)
    frames: dict[str, dict[str, list]] = {a: {k: [] for k in ("grey", "depth", "mask")} for a in AGENTS}
    update = VisualOdometry.update

    def recorded(self, image, depth, mask=None):
        a = next((a for a in AGENTS if policy.vo[a] is self), None)  # the policy's (made at reset)
        if a is not None:
            f = frames[a]
            f["grey"].append(to_grey(image).copy())
            f["depth"].append(np.array(depth, dtype=np.float32))
            f["mask"].append(np.ones(np.shape(depth), bool) if mask is None else np.array(mask, dtype=bool))
        return update(self, image, depth, mask)

    extra: dict[str, dict[str, list]] = {
        a: {k: [] for k in ("truth", "time", "online", "valid")} for a in AGENTS
    }
    VisualOdometry.update = recorded
    try:
        obs, _ = env.reset(seed=0)
        policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
        while env.agents:
            counts = {a: len(frames[a]["grey"]) for a in AGENTS}
            actions = policy.act(obs)
            for a in AGENTS:
                if len(frames[a]["grey"]) > counts[a]:  # a frame this tick: the state it shows
                    res = policy.vo[a].last_result
                    e = extra[a]
                    e["truth"].append(camera.true_camera(a))
                    e["time"].append(float(env.data.time))
                    e["online"].append(np.array(res.pose, dtype=float))
                    e["valid"].append(bool(res.valid))
            obs, *_ = env.step(actions)
    finally:
        VisualOdometry.update = update
    out = {}
    for a in AGENTS:
        f, e = frames[a], extra[a]
        out[a] = Recording(
            grey=np.array(f["grey"], dtype=np.uint8),
            depth=np.array(f["depth"], dtype=np.float32),
            mask=np.array(f["mask"], dtype=bool),
            truth=np.array(e["truth"], dtype=float).reshape(-1, 4, 4),
            time=np.array(e["time"], dtype=float),
            online=np.array(e["online"], dtype=float).reshape(-1, 4, 4),
            online_valid=np.array(e["valid"], dtype=bool),
        )
    return out, np.array(policy.K, dtype=float)


def save(path: Path, recordings: dict[str, Recording], K: np.ndarray, meta: dict[str, Any]) -> None:
    """Writes a recording (compressed npz; masks bit-packed)."""
    arrays: dict[str, np.ndarray] = {"K": K, "meta": np.array(repr(sorted(meta.items())))}
    for a, r in recordings.items():
        for field in dataclasses.fields(Recording):
            value = getattr(r, field.name)
            arrays[f"{a}/{field.name}"] = np.packbits(value, axis=-1) if field.name == "mask" else value
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)


def load(path: Path) -> tuple[dict[str, Recording], np.ndarray, str]:
    """Reads a recording written by :func:`save`: ``(recordings, K, meta)``."""
    with np.load(path) as z:
        recordings = {}
        for a in AGENTS:
            values = {f.name: z[f"{a}/{f.name}"] for f in dataclasses.fields(Recording)}
            width = values["grey"].shape[-1]
            values["mask"] = np.unpackbits(values["mask"], axis=-1, count=width).astype(bool)
            recordings[a] = Recording(**values)
        return recordings, z["K"], str(z["meta"])


def _heading(T: np.ndarray) -> float:
    """Heading of a camera's optical axis (its z) in the world's xy plane [rad]."""
    return float(np.arctan2(T[1, 2], T[0, 2]))


def replay(recording: Recording, K: np.ndarray, options: Any) -> dict[str, Any]:
    """The odometry with ``options`` on a recording, measured against the true camera.

    Args:
        recording: one robot's frames.
        K: intrinsics (3 x 3) [px].
        options: ``VisualOdometryOptions``.

    Returns:
        ``frames``, ``valid_pct``, ``keyframes``, ``segments``, ``ms_per_frame`` (mean),
        ``heading_max_mrad``, ``heading_end_mrad``, ``position_max_mm``, ``position_end_mm``,
        ``net_m`` (the true camera's distance from its first to its last frame), and ``poses``
        (N, 4, 4) with ``valid`` (N,).
    """
    from baseline.perception.transforms import invert
    from baseline.perception.visual_odometry import VisualOdometry

    vo = VisualOdometry(K, options)
    n = len(recording.grey)
    poses, valid = np.zeros((n, 4, 4)), np.zeros(n, bool)
    keyframes, segments, spent = 0, set(), 0.0
    heading_err, position_err = [], []
    base: tuple[int, np.ndarray] | None = None
    now = time.perf_counter
    for i in range(n):
        t0 = now()
        res = vo.update(recording.grey[i], recording.depth[i], recording.mask[i])
        spent += now() - t0
        poses[i], valid[i] = res.pose, res.valid
        if not res.valid:
            continue
        keyframes += int(res.keyframe)
        segments.add(res.segment)
        truth = recording.truth[i]
        if base is None or base[0] != res.segment:
            base = (res.segment, truth @ invert(res.pose))
        est = base[1] @ res.pose
        d = _heading(est) - _heading(truth)
        heading_err.append(1000.0 * float((d + np.pi) % (2.0 * np.pi) - np.pi))
        position_err.append(1000.0 * float(np.linalg.norm(est[:3, 3] - truth[:3, 3])))
    net = float(np.linalg.norm(recording.truth[-1, :3, 3] - recording.truth[0, :3, 3])) if n else 0.0
    nan = float("nan")
    return {
        "frames": n,
        "valid_pct": 100.0 * float(valid.mean()) if n else nan,
        "keyframes": keyframes,
        "segments": len(segments),
        "ms_per_frame": 1000.0 * spent / n if n else nan,
        "heading_max_mrad": float(np.max(np.abs(heading_err))) if heading_err else nan,
        "heading_end_mrad": heading_err[-1] if heading_err else nan,
        "position_max_mm": float(np.max(position_err)) if position_err else nan,
        "position_end_mm": position_err[-1] if position_err else nan,
        "net_m": net,
        "poses": poses,
        "valid": valid,
    }


def variant_options(text: str) -> Any:
    """The pipeline's odometry options with a variant's ``KEY=VALUE,KEY=VALUE`` fields over them.

    Raises:
        OptionsError: a malformed pair or a field ``VisualOdometryOptions`` does not have or accept.
    """
    from baseline.policy import default_stage_options, override_pairs

    return override_pairs(default_stage_options("visual_odometry"), [p for p in text.split(",") if p.strip()])


def main() -> None:  # long: a CLI read top to bottom
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--map", default="paper_1")
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument(
        "--frames", type=Path, default=None, help="recording path (default runs/vo_frames_MAP_S.npz)"
    )
    p.add_argument("--variant", action="append", default=[], metavar="KEY=VALUE,...",
                   help="VisualOdometryOptions fields over the pipeline's (repeatable)")  # fmt: skip
    args = p.parse_args()
    from baseline.errors import OptionsError

    variants = {"pipeline default": variant_options("")}
    for text in args.variant:
        try:
            variants[text] = variant_options(text)
        except OptionsError as exc:
            p.error(str(exc))
    core = use_one_core()
    meta = {"map": args.map, "seconds": args.seconds}
    path = args.frames or Path(
        f"runs/vo_frames_{args.map.replace(':', '_').replace('/', '_')}_{args.seconds:g}.npz"
    )
    recordings = None
    if path.exists():
        try:
            recordings, K, stored = load(path)
        except (OSError, ValueError, KeyError) as exc:  # not an npz, or not one of ours
            p.error(f"{path} is not a recording of benchmarks.vo_replay ({type(exc).__name__}: {exc})")
        if stored != repr(sorted(meta.items())):
            p.error(f"{path} holds another recording ({stored}); pass another --frames")
        print(f"frames read from {path}")
    if recordings is None:
        t0 = time.perf_counter()
        recordings, K = record(args.map, args.seconds)
        save(path, recordings, K, meta)
        print(f"recorded {args.seconds:g} s of {args.map} in {time.perf_counter() - t0:.0f} s to {path}")
    rows, records = [], []
    keys = ["frames", "valid_pct", "keyframes", "segments", "ms_per_frame", "heading_max_mrad",
            "heading_end_mrad", "position_max_mm", "position_end_mm", "net_m"]  # fmt: skip
    for name, options in variants.items():
        for a in AGENTS:
            r = replay(recordings[a], K, options)
            if name == "pipeline default":
                same = bool(np.array_equal(r["poses"], recordings[a].online))
                same &= bool(np.array_equal(r["valid"], recordings[a].online_valid))
                print(f"{a}: the pipeline-default replay {'reproduces' if same else 'DIFFERS FROM'} "
                      f"the online odometry")  # fmt: skip
            rows.append([name, a, *(r[k] for k in keys)])
            records.append({"variant": name, "robot": a, **{k: r[k] for k in keys}})
    print_table(
        f"Visual odometry replayed on {args.seconds:g} s of {args.map} (open loop, one core: cpu {core}; "
        "errors against the true camera, each segment aligned at its first frame)",
        [
            "variant",
            "robot",
            "frames",
            "valid %",
            "keyframes",
            "segments",
            "ms/frame",
            "yaw max [mrad]",
            "yaw end [mrad]",
            "pos max [mm]",
            "pos end [mm]",
            "net [m]",
        ],  # fmt: skip
        rows,
    )
    write_json(args.json, {"map": args.map, "seconds": args.seconds, "frames": str(path), "rows": records})


if __name__ == "__main__":
    main()
