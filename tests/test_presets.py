"""configs/: one preset per paper run (task x method), each a config train accepts as it stands."""

import itertools

import pytest

from warp_quad import train
from warp_quad.env.config import TASKS
from warp_quad.learn.config import METHODS, env_config
from warp_quad.learn.presets import config_path, preset_dir, preset_names
from warp_quad.utils.config import ConfigError

PRESETS = preset_names()
PAPER_TASKS = ("walk4", "walk3", "walk2", "walk1")  # Table 1's; the failure tasks (docs/FAILURES.md) have no preset


def test_there_is_one_preset_per_paper_task_and_method():
    assert set(PAPER_TASKS) <= set(TASKS)
    assert PRESETS == sorted(f"{task}_{method}" for task, method in itertools.product(PAPER_TASKS, METHODS))


@pytest.mark.parametrize("name", PRESETS)
def test_every_preset_resolves_to_its_run_with_the_paper_settings(name):
    task, method = name.split("_")
    cfg = train.resolve_config(
        train.build_parser().parse_args(["--config", str(preset_dir() / f"{name}.yaml"), "--device", "cpu"])
    )
    assert (cfg.env.task.name, cfg.run.method, cfg.env.device) == (task, method, "cpu")
    assert cfg.env.num_envs == 4096 and cfg.learner.actor_hidden_dims == [512, 256, 128]  # the file, not CPU defaults
    env = env_config(cfg)  # the environment settings are valid too
    assert (env.sim.stiffness, env.sim.damping, env.sim.action_scale) == (85.0, 2.0, 0.5)
    assert env.task.name == task and env.action.mode == ("ours" if method == "ours" else "offsets")
    assert env.randomization.enabled


def test_a_preset_is_found_by_name_and_command_line_flags_win_over_it():
    args = train.build_parser().parse_args(
        ["--config", "walk2_ppo", "--device", "cpu", "--num-envs", "8", "learner.gamma=0.9"]
    )
    cfg = train.resolve_config(args)
    assert (cfg.env.task.name, cfg.run.method, cfg.env.num_envs, cfg.learner.gamma) == ("walk2", "ppo", 8, 0.9)
    assert config_path("walk2_ppo") == preset_dir() / "walk2_ppo.yaml"


def test_an_unknown_preset_name_lists_the_presets():
    with pytest.raises(ConfigError, match="walk4_ours"):
        config_path("walk5_ours")


def test_walk2_trains_with_its_own_entropy_bonus_unless_a_file_flag_or_override_sets_it():
    def bonus(*argv):
        cfg = train.resolve_config(train.build_parser().parse_args([*argv, "--device", "cpu"]))
        return cfg.env.task.name, cfg.learner.entropy_coef_continuous

    assert bonus("--task", "walk2") == ("walk2", 0.01)  # the task's own setting (TASK_LEARNER_DEFAULTS)
    assert bonus("--task", "walk2", "learner.gamma=0.9") == ("walk2", 0.01)  # other overrides leave it
    assert bonus("--task", "walk2", "learner.entropy_coef_continuous=0") == ("walk2", 0.0)  # an override wins
    assert bonus("--task", "walk3") == ("walk3", 0.0) and bonus() == ("walk4", 0.0)  # the other tasks: none
    assert bonus("--config", "walk4_ours", "--task", "walk2") == ("walk2", 0.0)  # the file sets it
    assert bonus("--config", "walk2_mappo") == ("walk2", 0.01)
