"""One reader for the env's and the baseline's options: mappings (YAML) and KEY=VALUE text."""

from __future__ import annotations

import argparse

import pytest

from baseline.errors import OptionsError
from baseline.policy import ScriptedPolicyOptions
from envs.config import CotransportOptions, FaultOptions
from envs.errors import ConfigError
from envs.options_io import apply_pairs, from_mapping, pairs_mapping


def test_env_and_policy_mappings_go_through_the_same_reader():
    values = {"camera_rate_hz": 10, "faults": {"depth_noise_std": [0.001, 0.004]}}
    env = from_mapping(CotransportOptions, values, "env", ConfigError)
    assert env == CotransportOptions.from_dict(values)
    assert env.camera_rate_hz == 10.0 and isinstance(env.camera_rate_hz, float)  # an int read as a number
    assert env.faults.depth_noise_std == (0.001, 0.004)  # a list read as a (low, high) range
    nested = {"walking": {"gait": {"zmp_inset": 0.02}}}
    policy = from_mapping(ScriptedPolicyOptions(), nested, "policy", OptionsError)
    assert policy == ScriptedPolicyOptions().with_overrides(["walking.gait.zmp_inset=0.02"])
    assert policy.walking.hand_task is False  # the stage starts from the pipeline's choice


def test_key_value_text_reads_each_kind_and_the_env_ranges():
    got = pairs_mapping(CotransportOptions, ["camera_rate_hz=7.5", "faults.encoder_noise_std=[0.001, 0.003]",
                                             "faults.depth_noise_std=0.002", "faults.plain_floor=yes",
                                             "max_cycles=200"], ConfigError)  # fmt: skip
    faults = {"encoder_noise_std": (0.001, 0.003), "depth_noise_std": 0.002, "plain_floor": True}
    assert got == {"camera_rate_hz": 7.5, "max_cycles": 200, "faults": faults}
    slip = ["faults.foot_slip=[[[1.0, 2.0], 3.0, 0.01]]"]
    env = apply_pairs(CotransportOptions, slip, "--env", ConfigError)
    assert env.faults.foot_slip == (((1.0, 2.0), 3.0, 0.01),)  # entries of ranges, as YAML
    assert apply_pairs(FaultOptions(), [], "faults", ConfigError) == FaultOptions()


@pytest.mark.parametrize(
    ("values", "words"),
    [
        ({"max_cycles": 1.5}, ["env: max_cycles", "whole number"]),
        ({"camera_rate_hz": "fast"}, ["camera_rate_hz", "a number"]),
        ({"faults": {"nope": 1}}, ["faults.nope", "valid options of faults", "depth_noise_std"]),
        ({"nope": 1}, ["'nope'", "camera_rate_hz"]),
        ({"faults": 3}, ["faults holds FaultOptions", "mapping"]),
        ({"faults": {"depth_noise_std": -1.0}}, ["depth_noise_std"]),  # the class's own check
    ],
)
def test_bad_mappings_name_the_key_and_the_valid_choices(values, words):
    with pytest.raises(ConfigError) as err:
        from_mapping(CotransportOptions, values, "env", ConfigError)
    for w in words:
        assert w in str(err.value), str(err.value)


@pytest.mark.parametrize(
    ("pair", "words"),
    [
        ("camera_rate_hz=fast", ["camera_rate_hz", "float"]),
        ("faults.nope=1", ["faults.nope", "FaultOptions has fields"]),
        ("faults=1", ["holds an options dataclass", "faults.FIELD=VALUE"]),
        ("camera_rate_hz", ["not KEY=VALUE"]),
        ("faults.plain_floor=perhaps", ["plain_floor", "'true'"]),
    ],
)
def test_bad_pairs_name_the_key_and_the_valid_choices(pair, words):
    with pytest.raises(ConfigError) as err:
        apply_pairs(CotransportOptions, [pair], "--env", ConfigError)
    for w in words:
        assert w in str(err.value), str(err.value)


def test_the_clis_env_option_reads_as_the_policy_option_does(capsys):
    from evaluation.cli import add_env_argument, env_options

    p = argparse.ArgumentParser(prog="x")
    add_env_argument(p)
    args = p.parse_args(["--env", "camera_rate_hz=7.5", "--env", "reward.progress=5"])
    assert env_options(p, args) == {"camera_rate_hz": 7.5, "reward": {"progress": 5.0}}
    for bad, words in (("camera_rate_hz=fast", "camera_rate_hz"), ("map=paper_2", "set by the benchmark"),
                       ("faults.depth_noise_std=0.01", "set by the benchmark")):  # fmt: skip
        with pytest.raises(SystemExit):
            env_options(p, p.parse_args(["--env", bad]))
        assert words in capsys.readouterr().err
