"""Baseline evaluation: the scripted pipeline carries the table through maps; metrics, plots, videos.

    python -m evaluation.evaluate --maps paper_1 --episodes 1 --out runs/eval [--json PATH]
        [--video [--video-fps 5] [--video-size 1280x720] [--video-speed 2] [--video-still 60]]
        [--seeds 0,1] [--faults blackout,slip,moved,plain,noise] [--sync reflection+visual]
        [--max-seconds 300] [--policy KEY=VALUE ...] [--env KEY=VALUE ...]

Per episode (ground truth from ``infos``, for metrics only): success (table delivered, no fall, no
collision), collisions, falls, time, table path length, mean velocity, sync error in X, Y and yaw
(mean and std), hand oscillation (peak-to-peak lateral motion of the hands' midpoint about the
table's path), planner statistics. Writes ``OUT/episodes.json``, ``OUT/episodes.csv``,
``OUT/<episode>_map.png`` (trajectories over the map), ``OUT/<episode>_sync.png`` (sync error over
time) and, with ``--video``, ``OUT/<episode>.mp4`` and a still ``OUT/<episode>.png``: the demo video
(``evaluation.video``: a camera following the pair, the head cameras, the top-down map with what the
pair planned and mapped; ``--video-fps``, ``--video-size WxH``, ``--video-speed``,
``--video-still SECONDS``); prints summary tables. ``--policy`` overrides
plain fields of ``ScriptedPolicyOptions`` (``ScriptedPolicyOptions.with_overrides``; ``--sync``
sets the synchronisation mode); ``--env`` sets ``cotransport_v1`` options (``camera_rate_hz=7.5``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from evaluation.episode import FAULTS, EpisodeMetrics, run_episode
from evaluation.outputs import plot_episode, print_summary, write_results


def main(argv: list[str] | None = None) -> list[EpisodeMetrics]:
    """Command line entry point."""
    from baseline.policy import SYNC_MODES
    from envs.errors import CotransportError
    from envs.maps.region import ROS_FORMS, map_stem, split_maps
    from envs.maps.resolve import resolve_map
    from evaluation.cli import add_env_argument, add_policy_argument, env_options, policy_options
    from evaluation.video import add_video_arguments, video_options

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
