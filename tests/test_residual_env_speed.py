"""The residual env speed benchmark runs both views and both worker counts and writes its figures."""

import json


def test_the_benchmark_times_both_views_against_their_raw_physics(tmp_path, capsys):
    from benchmarks.residual_env_speed import main

    path = tmp_path / "speed.json"
    figures = main(["--steps", "5", "--vec-steps", "3", "--json", str(path)])
    record = json.loads(path.read_text())
    assert set(record["views"]) == set(figures["views"]) == {"per_robot", "centralised"}
    for view in record["views"].values():
        assert view["raw_ms"] > 0 and view["step_ms"] >= view["base_ms"] > 0
        assert view["ratio"] > 0 and view["env_ratio"] > 0
    for vec in record["vector"].values():
        assert vec["ticks_per_s_1"] > 0 and vec["ticks_per_s_2"] > 0
        assert vec["speedup"] == vec["ticks_per_s_2"] / vec["ticks_per_s_1"]
    out = capsys.readouterr().out
    assert "step / raw" in out and "speed-up" in out
