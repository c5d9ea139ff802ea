"""Where sweeps run: local processes or a Ray cluster (benchmarks.backends)."""

from __future__ import annotations

import json
import os

import pytest

from baseline.errors import OptionsError
from benchmarks.backends import Backend, BackendOptions, run_jobs


def _square(x: int) -> tuple[int, int]:
    return x, x * x


def test_bad_backend_options_name_the_problem_and_the_choices():
    with pytest.raises(OptionsError, match="process, ray"):
        BackendOptions("dask")
    with pytest.raises(OptionsError, match="workers"):
        BackendOptions(Backend.PROCESS, 0)
    with pytest.raises(OptionsError, match="backend=ray"):
        BackendOptions(Backend.PROCESS, 2, "auto")
    assert BackendOptions("ray").backend is Backend.RAY


@pytest.mark.parametrize("workers", [1, 2])
def test_local_processes_return_every_result_once(workers):
    got: list[tuple[int, int]] = []
    run_jobs(_square, list(range(7)), BackendOptions(Backend.PROCESS, workers), got.append)
    assert sorted(got) == [(k, k * k) for k in range(7)]


def test_a_local_ray_cluster_runs_a_two_worker_robustness_sweep(tmp_path, monkeypatch):
    """Two short episodes as Ray tasks on a 2-CPU local cluster; each record lands in the JSON."""
    from benchmarks import robustness

    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    out = tmp_path / "sweep.json"
    argv = ["--maps", "paper_1", "--seeds", "0,1", "--faults", "none", "--max-seconds", "0.3",
            "--backend", "ray", "--jobs", "2", "--json", str(out)]  # fmt: skip
    robustness.main(argv)
    records = json.loads(out.read_text())["episodes"]
    assert sorted(r["seed"] for r in records) == [0, 1]
    assert all(r["outcome"] == "timeout" and r["time_s"] == pytest.approx(0.3) for r in records)
    # a second run resumes: nothing left to run, the records stay
    robustness.main(argv)
    assert len(json.loads(out.read_text())["episodes"]) == 2


def test_robustness_rejects_an_address_without_ray(capsys):
    from benchmarks import robustness

    with pytest.raises(SystemExit):
        robustness.main(["--maps", "paper_1", "--seeds", "0", "--address", "auto"])
    assert "backend=ray" in capsys.readouterr().err
