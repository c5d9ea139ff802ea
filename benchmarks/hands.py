"""Fig. 10: lateral hand oscillation while walking, without and with hand stabilisation (Sec. 6.1).

One Nao walks 1 m forward on ``cotransport_v1`` with the same gait in every variant: arms holding
their posture (no hand task: the hands ride on the swaying torso), with the whole-body hand task
(Sec. 4.1), with the hand task plus the joint PID of Sec. 6.1 on the arms (the paper's gains, and
with the derivative sign flipped to damping), and with the hand task closed on the measured hand
deviation (``WalkingOptions.hand_feedback``; free hands only). The figure is the peak-to-peak
lateral excursion of each hand per gait cycle (two steps) during steady walking, averaged over the
cycles and both hands (ground truth, MuJoCo). Paper: 47.6, 16.4 and 10.3 mm. The goal (an 80 %
reduction, at most 5 mm) is judged on the paper's method, the hand task with the PID
(``PAPER_METHOD``); the best variant and the one the pipeline runs are printed beside it.

    python -m benchmarks.hands --json runs/hands.json --png runs/hands.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from baseline.control.pid import PidOptions
from baseline.locomotion.walking import WalkingController, WalkingOptions
from benchmarks.walking import EnvRobots, straight_trajectory, walk_pair

PAPER_MM = {
    "no_hand_task": 47.6,
    "hand_task": 16.4,
    "hand_task_pid": 10.3,
    "hand_task_pid_damped": 10.3,
    "hand_task_feedback": None,
}
VARIANTS = {
    "no_hand_task": WalkingOptions(hand_task=False),
    "hand_task": WalkingOptions(hand_task=True),
    # The paper's gains: Kp 1.8, Ki 0.01, Kd -0.02 on e = q_des - q_meas.
    "hand_task_pid": WalkingOptions(hand_task=True, pid=PidOptions()),
    # The same with a damping derivative term (Kd +0.02): the paper's sign is anti-damping here.
    "hand_task_pid_damped": WalkingOptions(hand_task=True, pid=PidOptions(kd=0.02)),
    # The hand task closed on the measured hand deviation (encoders + IMU), phase lead 30 ms.
    "hand_task_feedback": WalkingOptions(hand_task=True, hand_feedback=1.0),
}


PAPER_METHOD = "hand_task_pid"
"""The paper's hand stabilisation (Sec. 4.1's hand task with Sec. 6.1's joint PID): the goal's variant."""


def pipeline_variant() -> str:
    """The variant the scripted pipeline runs (its ``walking`` stage options), or ``"other"``."""
    from baseline.policy import default_stage_options

    walking = default_stage_options("walking")
    return next((name for name, opts in VARIANTS.items() if opts == walking), "other")


def record(options: WalkingOptions, distance: float = 1.0) -> dict:
    """Walk ``distance`` forward and record both grasp sites' and the torso's world positions every tick."""
    sim = EnvRobots(1)
    obs = sim.reset()
    ctrl = WalkingController(options=options)
    ctrl.reset(obs["r1"])
    ctrl.set_trajectory(*straight_trajectory((distance, 0.0, 0.0)))
    sites = [sim.model.site("r1/l_grasp").id, sim.model.site("r1/r_grasp").id]
    torso_id = sim.model.body("r1/torso").id
    t, hands, torso, fallen = [], [], [], False
    while ctrl.time < ctrl.timeline.end_time:
        out = ctrl.step(obs["r1"])
        obs = sim.step({"r1": out.action})
        t.append(ctrl.time)
        hands.append([sim.data.site_xpos[s].copy() for s in sites])
        torso.append(sim.data.xpos[torso_id].copy())
        if sim.fallen(0):
            fallen = True
            break
    plan = ctrl.plan
    return {
        "t": np.array(t),
        "hands": np.array(hands),
        "torso": np.array(torso),
        "fallen": fallen,
        "walk_start": plan.start_time,
        "walk_end": plan.end_time,
        "cycle": 2.0 * plan.step_time,
    }


def peak_to_peak(run: dict) -> float:
    """Mean per-cycle peak-to-peak lateral (y) excursion of the hands in steady walking [m]."""
    t, y = run["t"], run["hands"][:, :, 1]
    cycle = run["cycle"]
    start, end = run["walk_start"] + cycle, run["walk_end"] - cycle  # skip start and stop
    values = []
    k = start
    while k + cycle <= end + 1e-9:
        m = (t >= k) & (t < k + cycle)
        if m.any():
            values.extend(np.ptp(y[m], axis=0).tolist())
        k += cycle
    return float(np.mean(values)) if values else float("nan")


def pair_table_sway(options: WalkingOptions, distance: float = 1.0) -> float:
    """Mean per-cycle peak-to-peak lateral table motion while the pair carries it [m]."""
    p = walk_pair(straight=distance, turn=0.0, options=options, log=True, log_every=1)
    t = np.array(p.log["t"])
    y = np.array(p.log["table"])[:, 1]
    values, k = [], 3.0
    while k + 1.0 <= p.time - 3.0:
        m = (t >= k) & (t < k + 1.0)
        values.append(float(np.ptp(y[m])))
        k += 1.0
    return float(np.mean(values)) if values else float("nan")


def plot(runs: dict, figures: dict, path: str) -> None:
    """Lateral hand position against time for each variant (left hand), like Fig. 10."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    for name, run in runs.items():
        if name == "hand_task_pid" and figures[name] > 2 * figures["no_hand_task"]:
            continue  # unstable: it would hide the others
        y = run["hands"][:, 0, 1]
        ax.plot(run["t"], 1000 * (y - y[0]), label=f"{name}: {1000 * figures[name]:.1f} mm p-p")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("left hand lateral position [mm]")
    ax.set_title("Hand oscillation while walking (cf. Fig. 10 of Rioux et al. 2017)")
    ax.legend()
    ax.grid(alpha=0.3)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--png", default="runs/hands.png", help="plot path")
    args = parser.parse_args()
    runs = {name: record(opts) for name, opts in VARIANTS.items()}
    figures = {name: peak_to_peak(run) for name, run in runs.items()}
    base = figures["no_hand_task"]
    print(f"{'variant':22s} {'p-p [mm]':>9s} {'reduction':>10s} {'paper [mm]':>11s} {'fallen':>7s}")
    out = {}
    for name, value in figures.items():
        reduction = 1.0 - value / base
        print(
            f"{name:22s} {1000 * value:9.1f} {100 * reduction:9.1f}% "
            f"{'-' if PAPER_MM[name] is None else f'{PAPER_MM[name]:.1f}':>11s} "
            f"{runs[name]['fallen']!s:>7s}"
        )
        out[name] = {
            "peak_to_peak_mm": 1000 * value,
            "reduction": reduction,
            "paper_mm": PAPER_MM[name],
            "fallen": runs[name]["fallen"],
        }
    # The pair's table (both robots walking, hands welded): the paper's actual setting.
    pair = {
        "no_hand_task": pair_table_sway(WalkingOptions(hand_task=False)),
        "hand_task": pair_table_sway(WalkingOptions(hand_task=True)),
    }
    for name, value in pair.items():
        print(f"pair table, {name:11s} {1000 * value:9.1f} mm peak-to-peak (lateral, per second)")
    out["pair_table_mm"] = {k: 1000 * v for k, v in pair.items()}
    # The goal is judged on the paper's method (the hand task with Sec. 6.1's PID at its gains),
    # not on the best variant; the best and the pipeline's own variant are reported beside it.
    method = figures[PAPER_METHOD]
    goal = {"reduction>=80%": 1 - method / base >= 0.8, "<=5mm": 1000 * method <= 5.0}
    best = min(figures, key=figures.get)
    pipeline = pipeline_variant()
    print(f"goal on the paper's method ({PAPER_METHOD}): {goal}; best variant {best} "
          f"({1000 * figures[best]:.1f} mm); the pipeline runs {pipeline}")  # fmt: skip
    out.update(goal=goal, goal_variant=PAPER_METHOD, best_variant=best, pipeline_variant=pipeline)
    plot(runs, figures, args.png)
    out["png"] = args.png
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
