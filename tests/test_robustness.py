"""benchmarks.robustness and benchmarks.soak: parsing, outcomes, summaries, resuming (no episodes run)."""

import json
import math
from types import SimpleNamespace

import pytest

from benchmarks import robustness, soak
from benchmarks.stats import mcnemar_exact, wilson_interval


def test_seed_ranges_and_lists():
    assert robustness.parse_seeds("100-103,7") == [100, 101, 102, 103, 7]
    with pytest.raises(ValueError, match="backwards"):
        robustness.parse_seeds("5-3")
    with pytest.raises(ValueError):
        robustness.parse_seeds("a")


def test_map_lists_expand_paper_and_room_ranges():
    maps = robustness.parse_maps("paper,generated:2000-2002")
    assert maps == [
        *(f"paper_{i}" for i in range(1, 6)),
        "generated:2000",
        "generated:2001",
        "generated:2002",
    ]
    with pytest.raises(Exception, match="paper_9"):
        robustness.parse_maps("paper_9")


def _metrics(**kw):
    base = {"success": False, "termination": "", "collisions": 0, "phase": "walking"}
    return SimpleNamespace(**{**base, **kw})


@pytest.mark.parametrize(
    ("kw", "expected"),
    [
        ({"success": True, "termination": "goal_reached"}, robustness.Outcome.DELIVERED),
        ({"termination": "collision", "collisions": 1}, robustness.Outcome.COLLISION),
        ({"termination": "fall"}, robustness.Outcome.FALL),
        ({"termination": "goal_reached", "collisions": 2}, robustness.Outcome.COLLISION),
        ({"phase": "stopped"}, robustness.Outcome.STOPPED),
        ({"phase": "arrived"}, robustness.Outcome.ARRIVED_OFF_GOAL),
        ({}, robustness.Outcome.TIMEOUT),
    ],
)
def test_outcomes(kw, expected):
    assert robustness.outcome(_metrics(**kw)) is expected


def _record(variant, map_name, seed, success, faults="none", **kw):
    return {"variant": variant, "map": map_name, "seed": seed, "faults": faults, "success": success,
            "outcome": "delivered" if success else "collision", "final_distance_m": 0.05 if success else 1.0,
            "final_yaw_rad": 0.01, "min_clearance_m": 0.04, "track_error_max_m": 0.06, "time_s": 60.0,
            "real_time_factor": 1.5, "wall_s": 40.0, **kw}  # fmt: skip


def test_summary_rows_have_wilson_intervals_and_delivered_only_final_errors():
    records = [_record("base", "paper_1", s, s < 103) for s in range(100, 105)]
    records += [_record("base", "paper_2", s, True) for s in range(100, 105)]
    rows = robustness.summarise(records, [])["rows"]
    by_map = {r["map"]: r for r in rows}
    assert set(by_map) == {"paper_1", "paper_2", "all"}
    r = by_map["paper_1"]
    assert (r["successes"], r["episodes"]) == (3, 5)
    assert (r["wilson_low"], r["wilson_high"]) == tuple(wilson_interval(3, 5))
    assert r["causes"] == {"delivered": 3, "collision": 2}
    assert r["final_error_median_m"] == pytest.approx(0.05)  # the failures' 1 m left out
    assert by_map["all"]["successes"] == 8 and by_map["all"]["episodes"] == 10


def test_paired_table_matches_episodes_by_map_seed_and_faults():
    base = [_record("base", "paper_1", s, True) for s in range(100, 110)]
    variant = [_record("compare", "paper_1", s, s < 102) for s in range(100, 110)]
    paired = robustness.summarise(base + variant, ["a=1"])["paired"]
    assert (paired["both_success"], paired["base_only"], paired["variant_only"], paired["both_fail"]) == (
        2, 8, 0, 0,
    )  # fmt: skip
    assert paired["p_value"] == pytest.approx(mcnemar_exact(8, 0))


def test_a_run_resumes_from_its_json_and_writes_each_episode(tmp_path, monkeypatch):
    path = tmp_path / "run.json"
    ran = []

    def fake_run_one(job):
        variant, map_name, seed, fault = job[:4]
        ran.append((map_name, seed))
        return _record(variant, map_name, seed, seed % 2 == 0, fault)

    monkeypatch.setattr(robustness, "run_one", fake_run_one)
    monkeypatch.setattr("benchmarks.common.use_one_core", lambda: 0)  # leave the test process unpinned
    argv = ["--maps", "paper_1", "--seeds", "100-101", "--faults", "none", "--jobs", "1", "--json", str(path)]
    robustness.main(argv)
    assert ran == [("paper_1", 100), ("paper_1", 101)]
    saved = json.loads(path.read_text())
    assert len(saved["episodes"]) == 2 and saved["summary"]["rows"][0]["successes"] == 1
    assert saved["protocol"]["start_jitter"] == [0.05, 0.05, 0.05]
    ran.clear()
    robustness.main(
        ["--maps", "paper_1", "--seeds", "100-103", "--faults", "none", "--jobs", "1", "--json", str(path)]
    )
    assert ran == [("paper_1", 102), ("paper_1", 103)]  # the two it had are skipped
    assert len(json.loads(path.read_text())["episodes"]) == 4
    with pytest.raises(SystemExit, match="policy_overrides"):
        robustness.main([*argv, "--policy", "mirrored_gait=false"])


def test_unknown_fault_set_is_a_clear_error(capsys):
    with pytest.raises(SystemExit):
        robustness.main(["--faults", "realstic"])
    assert "realistic" in capsys.readouterr().err


def test_soak_memory_growth_is_the_slope_after_the_first_episode():
    def rss(k):  # the first episode pays 300 MB of set-up, then 1 MB per 100 simulated seconds
        return 500.0 + (300.0 if k == 0 else 0.0) + (k + 1)

    records = [{"simulated_s": 100.0, "total_simulated_s": 100.0 * (k + 1), "rss_mb": rss(k), "nan_ticks": 0,
                "exception": None, "wall_s": 10.0 * k} for k in range(6)]  # fmt: skip
    f = soak.figures(records)
    assert f["memory_growth_mb_per_simulated_hour"] == pytest.approx(36.0)  # 1 MB per 100 s
    assert f["exceptions"] == 0 and f["simulated_s"] == 600.0


def test_soak_fault_choices_are_valid_reset_options():
    import numpy as np

    from envs.config import CotransportOptions, with_episode_options

    rng = np.random.default_rng(0)
    for _ in range(10):
        _, options = soak.episode_options(rng)
        assert with_episode_options(CotransportOptions(cameras=False), options).start_jitter is not None
    assert math.isfinite(soak.resident_mb())
