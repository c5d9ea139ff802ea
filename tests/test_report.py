"""benchmarks.report: the README's quoted result tables are rendered from, and checked against, results/."""

import json
import re
from pathlib import Path

import pytest

from benchmarks import report
from benchmarks.report import (
    ReportError,
    block_text,
    check_readme,
    find_blocks,
    load_results,
    render_block,
    update_readme,
)
from benchmarks.stats import mcnemar_exact, wilson_interval

ROOT = Path(__file__).parents[1]


def _row(map_name, episodes, successes, **figures):
    failures = episodes - successes
    causes = {"delivered": successes, "collision": max(failures - 1, 0), "fall": min(failures, 1)}
    return {
        "variant": "base",
        "map": map_name,
        "faults": "none",
        "episodes": episodes,
        "successes": successes,
        "rate": successes / episodes if episodes else None,
        "causes": causes,
        "final_error_median_m": 0.04,
        "final_error_p90_m": 0.071,
        "min_clearance_median_m": 0.035,
        "track_error_max_p90_m": 0.082,
        "time_median_s": 60.14,
        "rtf_median": 1.437,
        **figures,
    }


def _payload(successes=7, paired=None):
    return {
        "machine": {"cpu": "Test CPU @ 3 GHz", "cores": 4, "python": "3.11.0", "packages": {}},
        "command": "python -m benchmarks.robustness --maps paper --seeds 100-109 --json results/x.json",
        "commit": "abc1234",
        "protocol": {},
        "episodes": [],
        "summary": {
            "rows": [
                _row("paper_1", 10, successes),
                _row("paper_2", 0, 0, final_error_median_m=None, final_error_p90_m=float("nan")),
                _row("all", 20, successes + 9),
            ],
            "paired": paired,
        },
    }


PAIRED = {
    "variant": "mirrored_gait=true",
    "both_success": 5,
    "base_only": 1,
    "variant_only": 7,
    "both_fail": 2,
}

README = """# Title

Some prose that must survive.

<!-- report:clean -->
old table
<!-- /report:clean -->

Between the blocks.
<!-- report:paired -->
<!-- /report:paired -->
Tail without newline"""


def _table_rows(markdown):
    return [line for line in markdown.splitlines() if line.startswith("| ") and "---" not in line]


def _cells(line):
    return [cell.strip() for cell in re.split(r"(?<!\\)\|", line)[1:-1]]


def test_render_block_shows_provenance_and_one_line_per_summary_row_in_order():
    payload = _payload()
    text = render_block(payload)
    first = text.splitlines()[0]
    assert payload["command"] in first and payload["commit"] in first and payload["machine"]["cpu"] in first
    header, *rows = _table_rows(text)
    assert _cells(header)[:3] == ["faults", "map", "episodes"]
    assert [_cells(r)[1] for r in rows] == [r["map"] for r in payload["summary"]["rows"]]
    assert "Paired" not in text


def test_rendered_cells_convert_metres_to_centimetres_and_mark_missing_figures():
    rows = _table_rows(render_block(_payload()))[1:]
    paper_1, paper_2 = _cells(rows[0]), _cells(rows[1])
    figure = _row("paper_1", 10, 7)
    assert (
        paper_1[5] == f"{100 * figure['final_error_median_m']:.1f} / {100 * figure['final_error_p90_m']:.1f}"
    )
    assert paper_1[6] == f"{100 * figure['min_clearance_median_m']:.1f}"
    assert paper_1[7] == f"{100 * figure['track_error_max_p90_m']:.1f}"
    assert paper_1[8] == f"{figure['time_median_s']:.1f}" and paper_1[9] == f"{figure['rtf_median']:.2f}"
    assert paper_1[4] == "collision 2, fall 1"
    assert paper_2[3] == "0/0" and paper_2[5] == report.MISSING


@pytest.mark.parametrize("successes", [0, 3, 7, 10])
def test_the_success_cell_shows_the_wilson_interval_of_its_counts(successes):
    row = _cells(_table_rows(render_block(_payload(successes)))[1])
    low, high = wilson_interval(successes, 10)
    expected = f"{successes}/10 ({10 * successes} %, 95 % CI {100 * low:.0f}-{100 * high:.0f} %)"
    assert row[3] == expected


def test_the_paired_table_shows_the_exact_mcnemar_p_value_of_its_counts():
    text = render_block(_payload(paired=PAIRED))
    assert PAIRED["variant"] in text
    cells = _cells(_table_rows(text)[-1])
    counts = [PAIRED[k] for k in ("both_success", "base_only", "variant_only", "both_fail")]
    assert cells[:4] == [str(n) for n in counts]
    assert float(cells[4]) == pytest.approx(
        mcnemar_exact(PAIRED["base_only"], PAIRED["variant_only"]), rel=5e-3
    )


def test_several_variants_get_a_variant_column():
    payload = _payload()
    payload["summary"]["rows"][1]["variant"] = "mirrored_gait=true"
    header, *rows = _table_rows(render_block(payload))
    assert _cells(header)[0] == "variant"
    assert [_cells(r)[0] for r in rows] == ["base", "mirrored_gait=true", "base"]


def test_update_readme_fills_the_blocks_and_leaves_the_rest_intact():
    results = {"clean": _payload(), "paired": _payload(paired=PAIRED)}
    new, updated = update_readme(README, results)
    assert updated == ["clean", "paired"]
    blocks = find_blocks(new)
    assert [b.name for b in blocks] == ["clean", "paired"]
    for block in blocks:
        assert new[block.start : block.end] == block_text(results[block.name])
    outside = re.sub(r"(<!-- report:(\w+) -->).*?(<!-- /report:\2 -->)", r"\1\3", new, flags=re.S)
    assert outside == re.sub(r"(<!-- report:(\w+) -->).*?(<!-- /report:\2 -->)", r"\1\3", README, flags=re.S)
    again, updated_again = update_readme(new, results)
    assert again == new and updated_again == []


def test_update_readme_reports_only_the_changed_block():
    results = {"clean": _payload(), "paired": _payload(paired=PAIRED)}
    new, _ = update_readme(README, results)
    results["clean"] = _payload(successes=9)
    newer, updated = update_readme(new, results)
    assert updated == ["clean"]
    assert check_readme(newer, results).ok and not check_readme(new, results).ok


def test_a_block_without_its_results_is_an_error_naming_the_file():
    with pytest.raises(ReportError, match=r"paired\.json"):
        update_readme(README, {"clean": _payload()})
    check = check_readme(README, {"clean": _payload(), "other": _payload()})
    assert check.missing == ["paired"] and check.stale == ["clean"] and check.unquoted == ["other"]


@pytest.mark.parametrize(
    "text, words",
    [
        ("<!-- report:a -->\n", "never closed"),
        ("<!-- /report:a -->\n", "without its opening"),
        ("<!-- report:a -->\n<!-- report:b -->\n<!-- /report:b -->\n<!-- /report:a -->", "inside"),
        ("<!-- report:a -->\n<!-- /report:b -->\n", "without its opening"),
    ],
)
def test_malformed_markers_are_errors(text, words):
    with pytest.raises(ReportError, match=words):
        find_blocks(text)


def test_results_without_a_summary_are_an_error_naming_the_file():
    payload = _payload()
    del payload["summary"]
    with pytest.raises(ReportError, match=r"clean\.json.*summary"):
        update_readme(README, {"clean": payload, "paired": _payload()})


def _write(tmp_path, readme, results):
    (tmp_path / "results").mkdir(exist_ok=True)
    for name, payload in results.items():
        (tmp_path / "results" / f"{name}.json").write_text(json.dumps(payload, indent=2))
    (tmp_path / "README.md").write_bytes(readme.encode())
    return ["--readme", str(tmp_path / "README.md"), "--results", str(tmp_path / "results")]


def test_main_rewrites_then_check_passes_then_detects_a_stale_block(tmp_path, capsys):
    readme = README.replace("\n", "\r\n")  # bytes outside the blocks survive, line endings included
    argv = _write(
        tmp_path, readme, {"clean": _payload(), "paired": _payload(paired=PAIRED), "extra": _payload()}
    )
    assert report.main(["--check", *argv]) == 1
    assert "block 'clean' differs" in capsys.readouterr().out
    assert report.main(argv) == 0
    out = capsys.readouterr().out
    assert "updated: block 'clean'" in out and "updated: block 'paired'" in out and "not quoted" in out
    written = (tmp_path / "README.md").read_bytes().decode()
    assert written.startswith(readme[: readme.index("<!-- report:clean -->")])
    assert written.endswith(readme[readme.index("<!-- /report:paired -->") :])
    assert report.main(["--check", *argv]) == 0
    _write(tmp_path, written, {"clean": _payload(successes=2)})
    assert report.main(["--check", *argv]) == 1
    assert "block 'clean' differs" in capsys.readouterr().out
    assert (tmp_path / "README.md").read_bytes().decode() == written  # --check writes nothing


def test_main_fails_on_a_block_whose_results_are_missing(tmp_path, capsys):
    argv = _write(tmp_path, README, {"clean": _payload()})
    assert report.main(["--check", *argv]) == 1
    assert "paired.json" in capsys.readouterr().out
    assert report.main(argv) == 1
    assert (tmp_path / "README.md").read_text() == README  # nothing written


def test_main_round_trips_nan_through_json(tmp_path):
    argv = _write(tmp_path, README, {"clean": _payload(), "paired": _payload(paired=PAIRED)})
    assert report.main(argv) == 0
    text = (tmp_path / "README.md").read_text()
    assert check_readme(text, load_results(tmp_path / "results")).ok


@pytest.mark.parametrize("document", report.DOCUMENTS, ids=lambda p: p.name)
def test_readme_blocks_match_results(document):
    # The README's and docs/results.md's tables are what `python -m benchmarks.report` renders.
    text = document.read_text(encoding="utf-8")
    results = load_results(ROOT / "results")
    assert find_blocks(text), f"{document} quotes no results"
    for block in find_blocks(text):
        assert block.name in results, f"{document} block {block.name!r}: results/{block.name}.json missing"
        assert text[block.start : block.end] == block_text(results[block.name]), (
            f"{document} block {block.name!r} is stale: run python -m benchmarks.report"
        )


def test_main_renders_every_document_it_is_given(tmp_path, capsys):
    argv = _write(tmp_path, README, {"clean": _payload(), "paired": _payload(paired=PAIRED)})
    (tmp_path / "more.md").write_text("Fuller:\n\n<!-- report:clean -->\n<!-- /report:clean -->\n")
    assert report.main([*argv, "--readme", str(tmp_path / "more.md")]) == 0
    assert "| none | paper_1 |" in (tmp_path / "more.md").read_text()
    assert check_readme((tmp_path / "README.md").read_text(), load_results(tmp_path / "results")).ok


def test_a_soak_result_renders_its_exceptions_nans_and_memory_growth():
    from benchmarks.report import render_block

    payload = {"machine": {"cpu": "Test CPU", "cores": 2}, "command": "python -m benchmarks.soak",
               "commit": "abc", "episodes_run": 31, "simulated_s": 3690.0, "exceptions": 0, "nan_ticks": 0,
               "rss_first_mb": 610.2, "rss_last_mb": 640.7,
               "memory_growth_mb_per_simulated_hour": 12.34}  # fmt: skip
    text = render_block(payload)
    assert "python -m benchmarks.soak" in text and "Test CPU" in text
    assert "| 31 | 1.02 | 0 | 0 | 610 -> 641 | 12.3 |" in text


def test_the_sync_table_pools_the_episodes_beside_the_papers_table_4():
    from benchmarks.report import sync_table

    episodes = [
        {"faults": "none", "sync_x_mean": 0.001, "sync_x_std": 0.0, "sync_y_mean": 0.0, "sync_y_std": 0.002,
         "sync_yaw_mean": None, "sync_yaw_std": None},
        {"faults": "none", "sync_x_mean": 0.003, "sync_x_std": 0.0, "sync_y_mean": 0.0, "sync_y_std": 0.002,
         "sync_yaw_mean": None, "sync_yaw_std": None},
    ]  # fmt: skip
    lines = sync_table(episodes)
    base = next(line for line in lines if line.startswith("| base"))
    # X: means 1 and 3 mm, no spread within: pooled 2 / 1 mm; Y: 0 / 2 mm; yaw: none measured.
    assert base == "| base | none | 2 | 2.00 / 1.00 | 0.00 / 2.00 | — |"
    assert any(line.startswith("| paper, Table 4 | real robots | — | 7.34 / 12.10") for line in lines)
    assert sync_table([{"faults": "none", "sync_x_mean": None}]) == []


def test_a_sweep_over_many_maps_shows_its_totals_only():
    from benchmarks.report import MAX_MAP_ROWS, summary_table

    def row(name):
        return {"faults": "none", "map": name, "episodes": 1, "successes": 1, "causes": {"delivered": 1}}

    many = [row(f"generated:{i}") for i in range(MAX_MAP_ROWS + 1)] + [row("all")]
    lines = summary_table(many)
    assert len(lines) == 3 and "| all |" in lines[2]  # header, rule, the total
    few = [row(f"generated:{i}") for i in range(MAX_MAP_ROWS)] + [row("all")]
    assert len(summary_table(few)) == 2 + MAX_MAP_ROWS + 1


def test_the_hands_benchmark_names_the_pipelines_variant_and_judges_the_papers_method():
    from benchmarks.hands import PAPER_METHOD, VARIANTS, pipeline_variant

    assert pipeline_variant() == "no_hand_task"  # the pipeline's walking stage: hand_task=False
    assert VARIANTS[PAPER_METHOD].hand_task and VARIANTS[PAPER_METHOD].pid is not None


_PROVENANCE = {"machine": {"cpu": "CPU X", "cores": 2}, "command": "python -m benchmarks.x",
               "commit": "abc1234"}  # fmt: skip


def test_a_stages_comparison_renders_each_stage_and_the_physics_ratio():
    from benchmarks.stages import compare_runs

    def run(commit, scale):
        rows = [{"stage": "env step", "ms_per_sim_s": 100.0 * scale},
                {"stage": "  physics (mj_step)", "ms_per_sim_s": 50.0}]  # fmt: skip
        return {"rows": rows, "physics_ratio": 10.0 * scale, "commit": commit, "wall_s": 9.0, "sim_s": 8.0,
                "end": "goal_reached"}  # fmt: skip

    payload = {**_PROVENANCE, **compare_runs(run("old", 1.0), run("new", 0.8)), "compared": ["a", "b"]}
    text = report.render_block(payload)
    assert "| env step | 100.0 | 80.0 | 0.80 |" in text
    assert "| &nbsp;&nbsp;physics (mj_step) | 50.0 | 50.0 | 1.00 |" in text
    assert "| **episode wall time / raw physics** | 10.00x | 8.00x | 0.80 |" in text
    with pytest.raises(ValueError, match="different stages"):
        compare_runs(run("old", 1.0), {**run("new", 1.0), "rows": [{"stage": "x", "ms_per_sim_s": 1.0}]})


def test_an_estimator_comparison_marks_the_pipelines_default():
    walk = {"valid_pct": 90.0, "error_mean": [0.001, -0.002, 0.003]}
    payload = {**_PROVENANCE, "table2": {},
               "summary": {"homography": {"rows_beating_paper": 8, "rows": 12, "mean_time_ms": 1.5},
                           "pnp": {"rows_beating_paper": 11, "rows": 12, "mean_time_ms": 2.5}},
               "table5_kinematic_walk": {"homography": walk, "pnp": walk},
               "table5_dynamic_walk": {"figures": {"pnp": walk}}}  # fmt: skip
    text = report.render_block(payload)
    assert "| pnp (default) | 11/12 | 2.50 | 90 | 1.0 | -2.0 | 3.0 | 90 | 1.0 | -2.0 | 3.0 |" in text
    assert "| homography | 8/12 | 1.50 | 90 | 1.0 | -2.0 | 3.0 | — | — | — | — |" in text


def test_a_residual_comparison_shows_each_policy_its_interval_and_mcnemar():
    def policy(name, delivered, test=None):
        s = {"policy": name, "episodes": 10, "delivered": delivered, "wilson_95": [0.2, 0.8], "falls": 1,
             "sync_mm": 3.25, "max_tilt_deg": 1.5, "effort": 2.0}  # fmt: skip
        return {**s, "mcnemar": test} if test else s

    test = {"p_value": 0.03125, "gain_points": 50.0}
    payload = {**_PROVENANCE, "seeds": [1000000, 1000009], "base": policy("base", 4),
               "models": [policy("base + m", 9, test)], "episodes": {}}  # fmt: skip
    text = report.render_block(payload)
    assert "Held-out seeds 1000000-1000009" in text
    assert "| base | 4/10 | 20-80 % | 1 | 3.2 | 1.50 | — | — |" in text
    assert "| base + m | 9/10 | 20-80 % | 1 | 3.2 | 1.50 | +50.0 | 0.0312 |" in text
