"""Residual env speed: the cameras-off walking residual env's cost per step against its raw physics.

    python -m benchmarks.residual_env_speed [--json PATH] [--steps 600] [--vec-steps 300] [--profile]

Per view (``per_robot`` and ``centralised``, zero residual, the walking task's faults) and per
10 ms step, in one run: the whole step (the view's ``step``), within it the two walking
controllers (the base policy) and the env's own ``step``, and the raw physics of that very step:
the env's state copied (``mj_copyData``, not timed) into a scratch ``MjData`` of the same model
and ``mj_step`` x ``substeps`` run on it. The ratio is the step's time over the raw physics' (medians
over the steps). The rest (``agents`` wrapper) is the step less the base and the env.

Then the vectorised throughput as training runs it: env ticks per second of ``--n-envs 1`` (in
process) and ``--n-envs 2`` (two worker processes), zero residuals, and the speed-up. Only where two
cores are free can it approach 2: the run first probes how many cores the process gets
(``benchmarks.env_speed.cores_available``). ``--profile`` adds the base controllers' costliest
functions (cProfile, own time).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import cProfile  # noqa: E402
import io  # noqa: E402
import pstats  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from agents.train_config import TrainConfig, View  # noqa: E402
from agents.walking_task import (  # noqa: E402
    WalkingTaskOptions,
    centralised_env,
    make_walking_env,
    per_robot_env,
)
from benchmarks.common import parser, print_table, write_json  # noqa: E402


class _Timed:
    """Wraps a callable and adds up the seconds spent in it; other attributes are the callable's."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.seconds = inner, 0.0

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        out = self.inner(*args, **kwargs)
        self.seconds += time.perf_counter() - start
        return out

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


class _TimedEnv:
    """The env with its ``step`` timed; every other attribute is the env's."""

    def __init__(self, env: Any) -> None:
        self.env, self.seconds = env, 0.0

    def step(self, actions: dict) -> Any:
        start = time.perf_counter()
        out = self.env.step(actions)
        self.seconds += time.perf_counter() - start
        return out

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)


def _view(name: str, task: WalkingTaskOptions) -> tuple[Any, Any, Any]:
    """A view, its zero-residual step, and its core."""
    if name == View.PER_ROBOT.value:
        view = per_robot_env(task)
        zero = {a: np.zeros(view.action_space(a).shape, np.float32) for a in view.possible_agents}
        return view, lambda: view.step(zero), view.core
    view = centralised_env(task)
    zero = np.zeros(view.action_space.shape, np.float32)
    return view, lambda: view.step(zero), view.core


def time_view(name: str, steps: int, seed: int = 0) -> dict[str, float]:
    """Per-step medians [ms]: whole step, base, env, raw physics; and the step/raw ratio."""
    task = WalkingTaskOptions()
    view, step, core = _view(name, task)
    view.reset(seed=seed)
    base = core.base_policy = _Timed(core.base_policy)
    env = core.env = _TimedEnv(core.env)
    model, data = env.model, env.data
    scratch = mujoco.MjData(model)
    substeps = env.options.substeps
    rows = []
    for _ in range(steps):
        mujoco.mj_copyData(scratch, model, data)
        start = time.perf_counter()
        mujoco.mj_step(model, scratch, nstep=substeps)
        raw = time.perf_counter() - start
        b0, e0 = base.seconds, env.seconds
        start = time.perf_counter()
        step()
        total = time.perf_counter() - start
        rows.append((total, base.seconds - b0, env.seconds - e0, raw))
        if not env.env.agents:
            view.reset()
    total, base_s, env_s, raw = (np.array(c) for c in zip(*rows, strict=True))
    return {
        "step_ms": 1e3 * float(np.median(total)),
        "base_ms": 1e3 * float(np.median(base_s)),
        "env_ms": 1e3 * float(np.median(env_s)),
        "wrapper_ms": 1e3 * float(np.median(total - base_s - env_s)),
        "raw_ms": 1e3 * float(np.median(raw)),
        "ratio": float(np.median(total / raw)),
        "ratio_of_means": float(total.sum() / raw.sum()),
        "env_ratio": float(np.median(env_s / raw)),
    }


def vec_throughput(view: str, n_envs: int, steps: int) -> float:
    """Env ticks per second of the training vector env with ``n_envs`` envs, zero residuals."""
    from agents.train import build_vec_env

    config = TrainConfig(view=view, n_envs=n_envs)
    venv = build_vec_env(config)
    venv.seed(0)
    venv.reset()
    zero = np.zeros((venv.num_envs, *venv.action_space.shape), np.float32)
    for _ in range(20):
        venv.step(zero)
    start = time.perf_counter()
    for _ in range(steps):
        venv.step(zero)
    wall = time.perf_counter() - start
    venv.close()
    return n_envs * steps / wall


def profile_base(steps: int) -> str:
    """The base controllers' 15 costliest functions (own time) over ``steps`` ticks."""
    view, step, core = _view(View.CENTRALISED.value, WalkingTaskOptions())
    view.reset(seed=0)
    profile = cProfile.Profile()
    base = core.base_policy

    def profiled(obs: Any) -> Any:
        return profile.runcall(base, obs)

    core.base_policy = profiled
    for _ in range(steps):
        step()
        if not core.env.agents:
            view.reset()
    out = io.StringIO()
    pstats.Stats(profile, stream=out).sort_stats("tottime").print_stats(15)
    return out.getvalue()


def cores_now() -> float:
    """How many cores the process gets now (2: a second one is free)."""
    from benchmarks.env_speed import cores_available

    env, _ = make_walking_env()
    return float(cores_available(env))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Command line entry point; returns the figures it prints."""
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=600, help="timed steps per view")
    p.add_argument("--vec-steps", type=int, default=300, help="timed vector steps per worker count")
    p.add_argument("--profile", action="store_true", help="print the base controllers' costliest functions")
    args = p.parse_args(argv)
    if args.steps < 1 or args.vec_steps < 1:
        p.error("--steps and --vec-steps must be >= 1")
    cores = cores_now()
    views = {v.value: time_view(v.value, args.steps) for v in View}
    rows = [[name, f["step_ms"], f["base_ms"], f["env_ms"], f["wrapper_ms"], f["raw_ms"], f["ratio"],
             f["env_ratio"]] for name, f in views.items()]  # fmt: skip
    print_table(
        f"Residual walking env, cameras off: ms per 10 ms step (medians of {args.steps}), "
        f"{cores:.2f} cores free at the start",
        ["view", "step", "base", "env", "wrapper", "raw physics", "step / raw", "env / raw"],
        rows,
    )
    vec = {}
    for view in View:
        one = vec_throughput(view.value, 1, args.vec_steps)
        two = vec_throughput(view.value, 2, args.vec_steps)
        vec[view.value] = {"ticks_per_s_1": one, "ticks_per_s_2": two, "speedup": two / one}
    print_table(
        "Training vector env: env ticks per second, zero residuals",
        ["view", "--n-envs 1", "--n-envs 2", "speed-up"],
        [[name, f["ticks_per_s_1"], f["ticks_per_s_2"], f["speedup"]] for name, f in vec.items()],
    )
    figures: dict[str, Any] = {"cores_free": cores, "steps": args.steps, "views": views, "vector": vec}
    if args.profile:
        figures["profile"] = profile_base(args.steps)
        print(figures["profile"])
    write_json(args.json, figures)
    return figures


if __name__ == "__main__":
    main()
