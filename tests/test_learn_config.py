"""Learner / run configs: device defaults, YAML round trip, overrides, validation messages."""

import pytest
import yaml

from warp_quad.learn.config import (
    ConfigError,
    TrainConfig,
    config_to_yaml,
    for_device,
    parse_overrides,
    update_from_dict,
)


def test_device_defaults_are_valid_and_scaled():
    cpu, cuda = for_device("cpu"), for_device("cuda:0")
    cpu.validate()
    cuda.validate()
    assert cuda.num_envs == 4096 and cuda.learner.actor_hidden_dims == [512, 256, 128]
    assert cpu.num_envs < cuda.num_envs and cpu.max_samples < cuda.max_samples
    with pytest.raises(ConfigError, match="'cpu', 'cuda' or 'cuda:N'"):
        for_device("tpu")


def test_resolved_yaml_round_trips_to_the_same_config():
    cfg = update_from_dict(for_device("cpu"), parse_overrides(["learner.gamma=0.98", "env.sim.decimation=11", "seed=4"]))
    again = update_from_dict(TrainConfig(), yaml.safe_load(config_to_yaml(cfg)))
    assert again == cfg and again.learner.gamma == 0.98 and again.env == {"sim": {"decimation": 11}}


def test_overrides_nest_and_accept_bare_learner_fields():
    nested = parse_overrides(["gamma=0.9", "num_envs=8", "env.randomization.enabled=false", "env.task.penalised_legs=[RH]",
                              "learner.actor_hidden_dims=[32, 32]"])
    assert nested == {
        "learner": {"gamma": 0.9, "actor_hidden_dims": [32, 32]},
        "num_envs": 8,
        "env": {"randomization": {"enabled": False}, "task": {"penalised_legs": ["RH"]}},
    }
    merged = update_from_dict(TrainConfig(env={"randomization": {"mass": False}}), {"env": nested["env"]})
    assert merged.env["randomization"] == {"mass": False, "enabled": False}  # deep merge keeps the other keys


@pytest.mark.parametrize(
    "values, message",
    [
        ({"learner": {"gamma": 1.5}}, "learner.gamma must be a number in \\[0, 1\\]"),
        ({"learner": {"reward_mode": "solo"}}, "learner.reward_mode must be one of team, agent"),
        ({"learner": {"agent_id_input": "maybe"}}, "auto, always, never"),
        ({"learner": {"normalize_values": "yes"}}, "learner.normalize_values must be true or false"),
        ({"learner": {"num_choices": 1}}, "num_choices must be an integer >= 2"),
        ({"num_envs": 0}, "num_envs must be a positive integer"),
        ({"method": "a2c"}, "method must be one of ours, mappo, ppo"),
        ({"task": "walk0"}, "task must be one of walk4, walk3, walk2, walk1"),
        ({"learner": {"min_learning_rate": 0.1, "max_learning_rate": 0.01}}, "exceeds max_learning_rate"),
    ],
)
def test_invalid_values_are_named(values, message):
    with pytest.raises(ConfigError, match=message):
        update_from_dict(TrainConfig(), values).validate()


def test_wrong_types_and_unknown_keys_are_rejected():
    with pytest.raises(ConfigError, match="num_envs must be of type int"):
        update_from_dict(TrainConfig(), {"num_envs": "many"})
    with pytest.raises(ConfigError, match="unknown key 'lerner'"):
        update_from_dict(TrainConfig(), {"lerner": {}})
    with pytest.raises(ConfigError, match="learner.<field>"):
        parse_overrides(["warp_speed=9"])
