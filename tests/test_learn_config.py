"""Learner / run configs: device defaults, YAML round trip, overrides, validation messages."""

import dataclasses
from pathlib import Path

import pytest
import yaml

from warp_quad.env.config import EnvConfig
from warp_quad.learn.checkpoint import load_checkpoint
from warp_quad.learn.config import (
    ConfigError,
    LearnerConfig,
    RunConfig,
    TrainConfig,
    complete_stored_config,
    config_to_yaml,
    env_config,
    for_device,
    parse_overrides,
    stored_env_config,
    update_from_dict,
)
from warp_quad.utils.config import from_dict, to_dict


def test_device_defaults_are_valid_and_scaled():
    cpu, cuda = for_device("cpu"), for_device("cuda:0")
    cpu.validate()
    cuda.validate()
    assert cuda.env.num_envs == 4096 and cuda.learner.actor_hidden_dims == [512, 256, 128]
    assert cuda.env.device == "cuda:0"  # a config may name a GPU this machine lacks
    assert cpu.env.num_envs == 128 and cpu.run.max_samples < cuda.run.max_samples
    with pytest.raises(ConfigError, match="'cpu', 'cuda' or 'cuda:N'"):
        for_device("tpu")


def test_the_run_config_has_three_sections_each_setting_in_one():
    cfg = for_device("cpu")
    assert [f.name for f in dataclasses.fields(TrainConfig)] == ["env", "learner", "run"]
    assert isinstance(cfg.env, EnvConfig) and isinstance(cfg.run, RunConfig) and isinstance(cfg.learner, LearnerConfig)
    run_fields = {f.name for f in dataclasses.fields(RunConfig)}
    assert not run_fields & {f.name for f in dataclasses.fields(EnvConfig)}  # no world count, device, seed twice
    assert not run_fields & {f.name for f in dataclasses.fields(LearnerConfig)}
    assert cfg.env.action.mode == "ours" and TrainConfig(run={"method": "ppo"}).env.action.mode == "offsets"


def test_resolved_yaml_round_trips_to_the_same_config():
    cfg = update_from_dict(
        for_device("cpu"), parse_overrides(["learner.gamma=0.98", "env.sim.decimation=11", "env.seed=4"])
    )
    text = config_to_yaml(cfg)
    again = update_from_dict(TrainConfig(), yaml.safe_load(text))
    assert again == cfg and again.learner.gamma == 0.98 and again.env.sim.decimation == 11 and again.env.seed == 4
    assert list(yaml.safe_load(text)) == ["env", "learner", "run"]
    assert yaml.safe_load(text)["env"]["asset"] == ""  # the packaged asset: no path of this machine in the file


def test_overrides_nest_and_accept_bare_learner_fields_and_the_flat_spellings():
    nested = parse_overrides(
        [
            "gamma=0.9",
            "num_envs=8",
            "max_samples=2e6",
            "task=walk3",
            "env.randomization.enabled=false",
            "env.task.penalised_legs=[RH]",
            "learner.actor_hidden_dims=[32, 32]",
            "run.episode_window=10",
        ]
    )
    assert nested == {
        "learner": {"gamma": 0.9, "actor_hidden_dims": [32, 32]},
        "env": {
            "num_envs": 8,
            "randomization": {"enabled": False},
            "task": {"name": "walk3", "penalised_legs": ["RH"]},
        },
        "run": {"max_samples": "2e6", "episode_window": 10},
    }
    merged = update_from_dict(TrainConfig(env={"randomization": {"mass": False}}), {"env": nested["env"]})
    assert merged.env.randomization.mass is False and merged.env.randomization.enabled is False  # a deep merge
    assert update_from_dict(TrainConfig(), nested).run.max_samples == 2_000_000
    assert parse_overrides(["num_envs=8", "env.num_envs=3"]) == {"env": {"num_envs": 3}}  # as any key twice: the last


@pytest.mark.parametrize(
    "values, message",
    [
        ({"learner": {"gamma": 1.5}}, "learner.gamma must be a number in \\[0, 1\\]"),
        ({"learner": {"reward_mode": "solo"}}, "learner.reward_mode must be one of team, agent"),
        ({"learner": {"agent_id_input": "maybe"}}, "auto, always, never"),
        ({"learner": {"normalize_values": "yes"}}, "learner.normalize_values must be true or false"),
        ({"learner": {"graph_act": "maybe"}}, "learner.graph_act must be true or false"),
        ({"learner": {"entropy_decay_samples": -1}}, "learner.entropy_decay_samples must be >= 0"),
        ({"learner": {"num_choices": 1}}, "num_choices must be an integer >= 2"),
        ({"env": {"num_envs": 0}}, "num_envs must be a positive integer"),
        ({"num_envs": 0}, "num_envs must be a positive integer"),
        ({"run": {"method": "a2c"}}, "run.method must be one of ours, mappo, ppo"),
        ({"env": {"task": {"name": "walk0"}}}, "unknown task 'walk0'"),
        ({"run": {"max_samples": 0}}, "run.max_samples must be a positive integer"),
        ({"learner": {"min_learning_rate": 0.1, "max_learning_rate": 0.01}}, "exceeds max_learning_rate"),
    ],
)
def test_invalid_values_are_named(values, message):
    with pytest.raises(ConfigError, match=message):
        update_from_dict(TrainConfig(), values).validate()


def test_wrong_types_and_unknown_keys_are_rejected():
    with pytest.raises(ConfigError, match="env.num_envs must be of type int"):
        update_from_dict(TrainConfig(), {"num_envs": "many"})
    with pytest.raises(ConfigError, match="unknown key 'lerner'"):
        update_from_dict(TrainConfig(), {"lerner": {}})
    with pytest.raises(ConfigError, match="unknown key 'run.max_sample'"):
        update_from_dict(TrainConfig(), {"run": {"max_sample": 3}})
    with pytest.raises(ConfigError, match="learner.<field>"):
        parse_overrides(["warp_speed=9"])


def test_env_settings_are_typed_and_validated_at_construction():
    cfg = TrainConfig(env={"sim": {"decimation": 11}})
    assert cfg.env.sim.decimation == 11 and cfg.env.sim.dt == 0.005  # the rest is the env's default
    assert env_config(cfg) == cfg.env and env_config(cfg) is not cfg.env
    with pytest.raises(ConfigError, match="bad environment settings: sim.dt must be > 0"):
        TrainConfig(env={"sim": {"dt": -1.0}})
    with pytest.raises(ConfigError, match="unknown key 'env.sim.dtt'"):
        update_from_dict(TrainConfig(), {"env": {"sim": {"dtt": 1}}})
    with pytest.raises(ConfigError, match="env.randomization.enabled must be true or false"):
        update_from_dict(TrainConfig(), {"env": {"randomization": {"enabled": "no"}}})
    with pytest.raises(ConfigError, match="env.action.mode='offsets' contradicts --method ours"):
        TrainConfig(env={"action": {"mode": "offsets"}})


def test_the_action_mode_follows_the_method_and_the_task_defaults_follow_the_task():
    cfg = update_from_dict(
        for_device("cpu"),
        {
            "env": {"task": {"name": "walk2", "episode_seconds": 2.0}, "num_envs": 3, "seed": 5},
            "run": {"method": "mappo"},
        },
    )
    env = env_config(cfg)
    assert (env.task.name, env.action.mode, env.num_envs, env.seed) == ("walk2", "offsets", 3, 5)
    assert env.task.target_height == 0.75 and env.task.episode_seconds == 2.0  # walk2's default, the override
    back = update_from_dict(cfg, {"env": {"task": {"name": "walk4"}}, "run": {"method": "ours"}})
    assert back.env.task.target_height == 0.45 and back.env.action.mode == "ours"
    with pytest.raises(ConfigError, match="env.action.mode='offsets' contradicts --method ours"):
        update_from_dict(cfg, {"env": {"action": {"mode": "offsets"}}, "run": {"method": "ours"}})
    portable = TrainConfig(env={"device": "cuda:99"})  # a config may name a GPU this machine lacks; the env may not
    with pytest.raises(ConfigError, match="unknown device 'cuda:99'"):
        env_config(portable)


COMMITTED_RUN = Path(__file__).resolve().parents[1] / "results/gpu_h200_2026-12-15/table1/walk2_ppo_seed0"


def test_a_committed_config_yaml_of_the_flat_layout_loads_in_its_sections():
    flat = yaml.safe_load((COMMITTED_RUN / "config.yaml").read_text())
    assert "num_envs" in flat and "run" not in flat  # written before the sections
    cfg = update_from_dict(TrainConfig(), complete_stored_config(flat), source="config.yaml")
    assert (cfg.env.task.name, cfg.run.method, cfg.env.num_envs, cfg.env.device) == ("walk2", "ppo", 4096, "cuda:0")
    assert (cfg.env.seed, cfg.run.max_samples, cfg.run.run_dir) == (flat["seed"], flat["max_samples"], flat["run_dir"])
    assert cfg.env.action.mode == "offsets" and cfg.learner.distribution == "gaussian"  # as that run was trained
    assert cfg.learner == from_dict(LearnerConfig, {**flat["learner"], "distribution": "gaussian"})
    again = update_from_dict(TrainConfig(), yaml.safe_load(config_to_yaml(cfg)))
    assert again == cfg  # and the sectioned file it becomes loads to the same config


def test_a_committed_policy_of_the_flat_layout_gives_its_environment():
    stored = load_checkpoint(COMMITTED_RUN / "policy.pt")["config"]
    assert "task" in stored and "env" in stored and "run" not in stored
    env, completed = stored_env_config(stored, source="policy.pt")
    assert (env.task.name, env.action.mode, env.device, env.num_envs) == ("walk2", "offsets", "cpu", 4096)
    assert completed["run"]["method"] == "ppo" and completed["env"]["device"] == stored["device"]


def test_config_dicts_written_by_the_previous_code_still_load():
    # the flat TrainConfig.to_dict stored env as a mapping of changes to EnvConfig, learner in full
    stored = {
        "task": "walk4",
        "method": "ours",
        "device": "cpu",
        "num_envs": 128,
        "max_samples": 230400,
        "seed": 0,
        "run_dir": "",
        "progress": True,
        "episode_window": 100,
        "torch_threads": 1,
        "env": {"randomization": {"enabled": False}, "sim": {"decimation": 11}},
        "learner": to_dict(for_device("cpu").learner),
    }
    cfg = update_from_dict(TrainConfig(), stored, source="checkpoint 'old.pt'")
    assert cfg.env.randomization.enabled is False and env_config(cfg).sim.decimation == 11
    assert cfg == update_from_dict(
        for_device("cpu"), {"env": {"randomization": {"enabled": False}, "sim": {"decimation": 11}}}
    )
    with pytest.raises(ConfigError, match="checkpoint 'old.pt': unknown key 'env.sim.frame_skip'"):
        update_from_dict(TrainConfig(), {**stored, "env": {"sim": {"frame_skip": 2}}}, source="checkpoint 'old.pt'")
    with pytest.raises(ConfigError, match="seed=0 and env.seed=3 disagree"):
        update_from_dict(TrainConfig(), {**stored, "env": {"seed": 3}})


def test_train_config_pickles_with_its_env_settings():
    import pickle

    cfg = TrainConfig(env={"sim": {"decimation": 11}, "task": {"episode_seconds": 2.0}})
    assert pickle.loads(pickle.dumps(cfg)) == cfg  # e.g. for worker processes
