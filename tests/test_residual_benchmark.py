"""benchmarks.residual: base and trained residuals on the same held-out seeds, with paired tests."""

import json

import pytest

from agents.evaluate import Outcome, TrainedResidual, check_held_out, evaluate
from agents.residual import HELD_OUT_SEEDS
from agents.train import train
from agents.train_config import PpoOptions, TrainConfig, View
from agents.walking_task import WalkingTaskOptions
from envs.errors import ConfigError

TASK = WalkingTaskOptions(max_cycles=40)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    ppo = PpoOptions(n_steps=32, batch_size=32, n_epochs=1)
    paths = []
    for seed in (0, 1):
        config = TrainConfig(task=TASK, ppo=ppo, timesteps=64, seed=seed, checkpoint_every=64)
        paths.append(train(config, out / f"seed{seed}").model)
    return paths


def test_the_benchmark_pairs_the_base_and_each_residual_on_held_out_seeds(models, tmp_path, capsys):
    from benchmarks.residual import main

    path = tmp_path / "residual.json"
    argv = ["--episodes", "2", "--json", str(path)]
    figures = main([*argv, "--model", str(models[0]), "--model", str(models[1])])
    record = json.loads(path.read_text())
    assert record["seeds"] == [HELD_OUT_SEEDS.start, HELD_OUT_SEEDS.start + 1]
    assert [e["seed"] for e in record["episodes"]["base"]] == record["seeds"][:1] + [record["seeds"][1]]
    for summary in [record["base"], *record["models"], record["pooled"]]:
        low, high = summary["wilson_95"]
        assert 0.0 <= low <= summary["success"] <= high <= 1.0
    assert record["pooled"]["episodes"] == 4 and record["pooled"]["mcnemar"]["both_fail"] >= 0
    for model in record["models"]:
        table = model["mcnemar"]
        assert table["both_success"] + table["base_only"] + table["variant_only"] + table["both_fail"] == 2
        assert 0.0 <= table["p_value"] <= 1.0
    assert figures["base"]["episodes"] == 2
    out = capsys.readouterr().out
    assert "McNemar p" in out and "2 runs pooled" in out and "Wilson 95 %" in out


def test_training_seeds_are_refused_and_a_model_needs_its_statistics_and_config(models, tmp_path):
    from benchmarks.residual import main

    with pytest.raises(ConfigError, match="not held out"):
        check_held_out([HELD_OUT_SEEDS.start, 7])
    with pytest.raises(SystemExit):
        main(["--episodes", "1", "--first-seed", "5"])
    with pytest.raises(ConfigError, match="tuning seeds"):
        from benchmarks.residual import compare

        compare([models[0]], [3_000_000], tuning=True)
    lonely = tmp_path / "model.zip"
    lonely.write_bytes(models[0].read_bytes())
    with pytest.raises(ConfigError, match="missing .*vecnormalize.pkl.*config.yaml"):
        TrainedResidual(lonely)


def test_an_untrained_residual_evaluates_to_the_base_episode_for_episode(tmp_path):
    # A new policy's mean residual is exactly zero: its deterministic episodes are the base's.
    import yaml
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.train import _new_model, build_vec_env, save

    config = TrainConfig(task=TASK, ppo=PpoOptions(n_steps=32, batch_size=32, n_epochs=1), timesteps=1)
    norm = VecNormalize(build_vec_env(config))
    save(_new_model(config, norm), tmp_path / "model.zip")
    norm.close()
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config.as_dict()))
    seeds = [HELD_OUT_SEEDS.start + 5, HELD_OUT_SEEDS.start + 6]
    base = evaluate(View.PER_ROBOT, TASK, seeds)
    assert evaluate(View.PER_ROBOT, TASK, seeds, TrainedResidual(tmp_path / "model.zip")) == base
    assert all(e.outcome in tuple(Outcome) and e.ticks <= 40 for e in base)


def test_two_workers_give_the_same_episodes_as_one(models, tmp_path):
    """The seeds split over worker processes: every episode is the one the single process runs."""
    from benchmarks.residual import main

    one = main(["--episodes", "3", "--model", str(models[0])])
    two = main(["--episodes", "3", "--model", str(models[0]), "--jobs", "2"])
    assert one["episodes"] == two["episodes"]
    assert [e["seed"] for e in two["episodes"]["base"]] == [HELD_OUT_SEEDS.start + k for k in range(3)]
