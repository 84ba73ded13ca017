"""Config validation: every bad value is named, with the allowed ones."""

import pytest

from warp_quad.env.config import EnvConfig, SimConfig, TaskConfig
from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.utils.config import ConfigError, apply_overrides, from_dict, load_yaml, to_dict


def test_unknown_task_names_the_allowed_ones():
    with pytest.raises(ConfigError, match=r"unknown task 'walk5'; allowed: walk4, walk3, walk2, walk1"):
        TaskConfig(name="walk5")
    with pytest.raises(ConfigError, match="unknown task"):
        QuadrupedEnv(task="hop", num_envs=2)


@pytest.mark.parametrize("count", [-1, 0, 2.5])
def test_bad_env_count(count):
    with pytest.raises(ConfigError, match=f"num_envs must be a positive integer, got {count!r}"):
        EnvConfig(num_envs=count)


def test_unknown_device():
    with pytest.raises(ConfigError, match=r"unknown device 'tpu'"):
        EnvConfig(device="tpu")
    with pytest.raises(ConfigError, match=r"unknown device 'cuda:7': this machine has cpu"):
        EnvConfig(device="cuda:7")


def test_missing_asset(tmp_path):
    with pytest.raises(ConfigError, match="asset file not found"):
        EnvConfig(asset=str(tmp_path / "missing.xml"))


def test_unknown_leg_and_bad_ranges():
    with pytest.raises(ConfigError, match=r"unknown leg\(s\) \['XX'\]"):
        TaskConfig(name="walk3", penalised_legs=("XX",))
    with pytest.raises(ConfigError, match="sim.dt must be > 0"):
        SimConfig(dt=-0.01)
    with pytest.raises(ConfigError, match="sim.decimation"):
        SimConfig(decimation=0)
    with pytest.raises(ConfigError, match="sim.solver_tolerance must be > 0"):
        SimConfig(solver_tolerance=0.0)
    with pytest.raises(ConfigError, match="must be >= 1e-06 .MuJoCo Warp's float32 floor"):
        SimConfig(solver_tolerance=1e-8)  # MuJoCo's own default, which MuJoCo Warp would silently raise


def test_task_defaults_fill_in():
    walk2 = TaskConfig(name="walk2")
    assert walk2.penalised_legs == ("LF", "RF") and walk2.posture_axis == "x"
    walk3 = TaskConfig(name="walk3", penalised_legs=["RH"])
    assert walk3.penalised_legs == ("RH",)


def test_yaml_and_overrides_round_trip(tmp_path):
    cfg = apply_overrides(
        EnvConfig(), ["num_envs=8", "task.name=walk2", "sim.decimation=11", "randomization.gains=false"]
    )
    assert cfg.num_envs == 8 and cfg.task.name == "walk2" and cfg.sim.decimation == 11 and not cfg.randomization.gains
    assert cfg.task.target_height == TaskConfig(name="walk2").target_height
    path = tmp_path / "env.yaml"
    import yaml

    path.write_text(yaml.safe_dump(to_dict(cfg)))
    again = from_dict(EnvConfig, load_yaml(path))
    assert to_dict(again) == to_dict(cfg)


def test_override_and_yaml_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown key 'sim.dtt' for SimConfig"):
        apply_overrides(EnvConfig(), ["sim.dtt=0.1"])
    with pytest.raises(ConfigError, match="must look like key.sub=value"):
        apply_overrides(EnvConfig(), ["num_envs"])
    bad = tmp_path / "bad.yaml"
    bad.write_text("num_envs: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_yaml(bad)
    with pytest.raises(ConfigError, match="does not exist"):
        load_yaml(tmp_path / "none.yaml")


def test_reward_weights_default_from_the_term_table_and_reject_unknown_terms():
    from warp_quad.kernels.env.rewards import REWARD_TERMS

    weights = TaskConfig(name="walk3", reward_weights={"angle": 0.5}).reward_weights
    assert list(weights) == [t.name for t in REWARD_TERMS]  # table order, for the kernel's weight array
    assert weights == {"gap": 1.0, "angle": 0.5, "contact_penalty": -1.0, "fall": 0.0}
    with pytest.raises(ConfigError, match=r"unknown reward term\(s\) \['speed'\] in task.reward_weights; known: gap"):
        TaskConfig(reward_weights={"speed": 1.0})
    with pytest.raises(ConfigError, match="task.reward_weights.gap must be a finite number"):
        TaskConfig(reward_weights={"gap": float("nan")})
    cfg = apply_overrides(EnvConfig(), ["task.reward_weights.contact_penalty=-2"])
    assert cfg.task.reward_weights["contact_penalty"] == -2.0 and cfg.task.reward_weights["gap"] == 1.0
