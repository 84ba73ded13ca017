"""Learner / run configs: device defaults, YAML round trip, overrides, validation messages."""

import pytest
import yaml

from warp_quad.learn.config import (
    ConfigError,
    TrainConfig,
    config_to_yaml,
    env_config,
    for_device,
    parse_overrides,
    update_from_dict,
)
from warp_quad.utils.config import to_dict


def test_device_defaults_are_valid_and_scaled():
    cpu, cuda = for_device("cpu"), for_device("cuda:0")
    cpu.validate()
    cuda.validate()
    assert cuda.num_envs == 4096 and cuda.learner.actor_hidden_dims == [512, 256, 128]
    assert cpu.num_envs < cuda.num_envs and cpu.max_samples < cuda.max_samples
    with pytest.raises(ConfigError, match="'cpu', 'cuda' or 'cuda:N'"):
        for_device("tpu")


def test_resolved_yaml_round_trips_to_the_same_config():
    cfg = update_from_dict(
        for_device("cpu"), parse_overrides(["learner.gamma=0.98", "env.sim.decimation=11", "seed=4"])
    )
    again = update_from_dict(TrainConfig(), yaml.safe_load(config_to_yaml(cfg)))
    assert again == cfg and again.learner.gamma == 0.98 and to_dict(again.env) == {"sim": {"decimation": 11}}


def test_overrides_nest_and_accept_bare_learner_fields():
    nested = parse_overrides(
        [
            "gamma=0.9",
            "num_envs=8",
            "env.randomization.enabled=false",
            "env.task.penalised_legs=[RH]",
            "learner.actor_hidden_dims=[32, 32]",
        ]
    )
    assert nested == {
        "learner": {"gamma": 0.9, "actor_hidden_dims": [32, 32]},
        "num_envs": 8,
        "env": {"randomization": {"enabled": False}, "task": {"penalised_legs": ["RH"]}},
    }
    merged = update_from_dict(TrainConfig(env={"randomization": {"mass": False}}), {"env": nested["env"]})
    assert to_dict(merged.env)["randomization"] == {"mass": False, "enabled": False}  # deep merge keeps the other keys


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


def test_env_settings_are_typed_and_validated_at_construction():
    cfg = TrainConfig(env={"sim": {"decimation": 11}})
    assert cfg.env == {"sim": {"decimation": 11}}  # only what the run changes; the rest is the env's default
    assert env_config(cfg).sim.decimation == 11 and env_config(cfg).sim.dt == 0.005
    with pytest.raises(ConfigError, match="bad environment settings: sim.dt must be > 0"):
        TrainConfig(env={"sim": {"dt": -1.0}})
    with pytest.raises(ConfigError, match="unknown key 'env.sim.dtt'"):
        update_from_dict(TrainConfig(), {"env": {"sim": {"dtt": 1}}})
    with pytest.raises(ConfigError, match="env.randomization.enabled must be true or false"):
        update_from_dict(TrainConfig(), {"env": {"randomization": {"enabled": "no"}}})
    with pytest.raises(ConfigError, match="env.seed is set by the run; use --seed"):
        TrainConfig(env={"seed": 3})
    with pytest.raises(ConfigError, match="env.task.name='walk2' contradicts --task walk4"):
        TrainConfig(env={"task": {"name": "walk2"}})


def test_run_fixed_env_fields_come_from_the_run():
    cfg = update_from_dict(
        for_device("cpu"),
        {"task": "walk2", "method": "mappo", "num_envs": 3, "seed": 5, "env": {"task": {"episode_seconds": 2.0}}},
    )
    env = env_config(cfg)
    assert (env.task.name, env.action.mode, env.num_envs, env.seed) == ("walk2", "offsets", 3, 5)
    assert env.task.target_height == 0.75 and env.task.episode_seconds == 2.0  # walk2's default, the override
    portable = TrainConfig(device="cuda:99")  # a config may name a GPU this machine lacks; the env may not
    with pytest.raises(ConfigError, match="unknown device 'cuda:99'"):
        env_config(portable)


def test_config_dicts_written_by_the_previous_code_still_load():
    # the previous TrainConfig.to_dict (dataclasses.asdict) stored env as a plain dict, learner in full
    stored = {**for_device("cpu").to_dict(), "env": {"randomization": {"enabled": False}, "sim": {"decimation": 11}}}
    cfg = update_from_dict(TrainConfig(), stored, source="checkpoint 'old.pt'")
    assert cfg.env["randomization"]["enabled"] is False and env_config(cfg).sim.decimation == 11
    with pytest.raises(ConfigError, match="checkpoint 'old.pt': unknown key 'env.sim.frame_skip'"):
        update_from_dict(TrainConfig(), {**stored, "env": {"sim": {"frame_skip": 2}}}, source="checkpoint 'old.pt'")


def test_train_config_pickles_with_its_env_override():
    import pickle

    cfg = TrainConfig(env={"sim": {"decimation": 11}, "task": {"episode_seconds": 2.0}})
    assert pickle.loads(pickle.dumps(cfg)) == cfg  # e.g. for worker processes
