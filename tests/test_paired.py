"""benchmarks.paired: two runs matched episode by episode."""

import json

import pytest

from benchmarks.paired import PairingError, main, pair_runs

PROTOCOL = {"start_jitter": [0.05, 0.05, 0.05], "posture_jitter": 0.01, "max_seconds": 300.0}


def _run(successes, commit):
    episodes = [{"variant": "base", "map": "paper_1", "seed": 100 + i, "faults": "none", "success": ok,
                 "outcome": "delivered" if ok else "collision", "final_distance_m": 0.01}
                for i, ok in enumerate(successes)]  # fmt: skip
    return {"protocol": PROTOCOL, "commit": commit, "episodes": episodes}


def test_the_shared_episodes_are_paired_and_counted():
    before = _run([True, False, False, True, False], "aaa")
    after = _run([True, True, True, False], "bbb")  # one episode fewer: not shared
    out = pair_runs(before, after)
    q = out["summary"]["paired"]
    assert (q["both_success"], q["base_only"], q["variant_only"], q["both_fail"]) == (1, 1, 2, 0)
    rows = {r["variant"]: r for r in out["summary"]["rows"]}
    assert rows["before"]["episodes"] == rows["after"]["episodes"] == 4
    assert rows["before"]["successes"] == 2 and rows["after"]["successes"] == 3
    assert {e["variant"] for e in out["episodes"]} == {"before", "after"}


def test_runs_on_other_protocols_or_episodes_are_refused(tmp_path, capsys):
    other = {**_run([True], "bbb"), "protocol": {**PROTOCOL, "posture_jitter": 0.0}}
    with pytest.raises(PairingError, match="protocols differ"):
        pair_runs(_run([True], "aaa"), other)
    moved = _run([True], "bbb")
    moved["episodes"][0]["seed"] = 7
    with pytest.raises(PairingError, match="share no episode"):
        pair_runs(_run([True], "aaa"), moved)
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_run([True], "aaa")))
    b.write_text(json.dumps(other))
    with pytest.raises(SystemExit):
        main([str(a), str(b)])
    assert "protocols differ" in capsys.readouterr().err
