"""Raw physics speed of the two-Nao-and-table scene: mj_step rate and real-time factor.

    python -m benchmarks.sim_speed [--json PATH] [--seconds 5]

The pair stands holding the table under position control (servo targets at the nominal posture).
Real-time factor = simulated seconds per wall-clock second, one core.
"""

from __future__ import annotations

import time

import mujoco

from benchmarks.common import parser, print_table, write_json
from envs.scene import SceneOptions, build_scene


def measure(timestep: float, sim_seconds: float, robots: int = 2) -> dict[str, float]:
    scene = build_scene(SceneOptions(timestep=timestep, robots=robots, table=robots == 2))
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    steps = int(round(sim_seconds / timestep))
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(scene.model, data)
    wall = time.perf_counter() - start
    return {
        "timestep_s": timestep,
        "robots": robots,
        "steps": steps,
        "steps_per_s": steps / wall,
        "real_time_factor": sim_seconds / wall,
        "wall_s_per_sim_s": wall / sim_seconds,
    }


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per case")
    args = p.parse_args()
    cases = [measure(0.002, args.seconds), measure(0.005, args.seconds), measure(0.002, args.seconds, 1)]
    print_table(
        "Raw mj_step speed (standing, position servos, one core)",
        ["scene", "timestep [ms]", "mj_step/s", "real-time factor", "wall s / sim s"],
        [
            ["pair + table" if c["robots"] == 2 else "one Nao", 1000 * c["timestep_s"], c["steps_per_s"],
             c["real_time_factor"], c["wall_s_per_sim_s"]]
            for c in cases
        ],
    )  # fmt: skip
    write_json(args.json, {"cases": cases})


if __name__ == "__main__":
    main()
