"""`python -m warp_quad.bench env|train|profile`: run tiny cases and write their JSON records (no timing asserts)."""

import json

import pytest

from warp_quad import bench


def test_bench_env_records_ours_and_bare_newton(tmp_path, capsys):
    out = tmp_path / "env.json"
    assert bench.main(["env", "--device", "cpu", "--num-envs", "2", "--steps", "2", "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["device"] == "cpu" and record["newton_version"] and "revision" in record["git"]
    (row,) = record["results"]
    assert row["num_envs"] == 2
    for key in ("bare_newton", "offsets", "ours", "ours-still"):
        assert row[key]["env_steps_per_s"] > 0
    assert row["ours"]["overhead_vs_bare"] == pytest.approx(
        row["bare_newton"]["env_steps_per_s"] / row["ours"]["env_steps_per_s"]
    )
    assert "bare Newton" in capsys.readouterr().out


def test_the_still_mode_runs_the_rmp_layer_but_moves_no_joint_target():
    from warp_quad.bench.env import MODES, zero_actions
    from warp_quad.env import QuadrupedEnv
    from warp_quad.env.config import ActionConfig, EnvConfig

    corrections = {}
    for mode in ("ours", "ours-still"):
        env = QuadrupedEnv(EnvConfig(num_envs=2, seed=3, action=ActionConfig(**MODES[mode])), randomize=True)
        env.reset()
        for _ in range(3):
            env.step(zero_actions(env))
        assert env.action_layer.uses_choice  # the RMP layer is the one stepping
        corrections[mode] = env.action_layer.joint_correction.numpy()
    assert abs(corrections["ours"]).max() > 1e-4  # the target RMP moves the legs under zero actions
    assert abs(corrections["ours-still"]).max() == 0.0  # the same kernels, their correction scaled to zero


def test_bench_train_records_each_method(tmp_path):
    out = tmp_path / "train.json"
    assert bench.main(["train", "--device", "cpu", "--num-envs", "2", "--iterations", "1", "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["results"]
    assert [r["method"] for r in rows] == ["ours", "mappo", "ppo"]
    for r in rows:
        assert r["samples"] == r["iterations"] * 24 * 2 and 0 < r["rollout_fraction"] < 1
        assert r["training_over_stepping"] > 0
        phases = r["rollout_ms_per_control_step"]  # the rollout's time, split: the phases add up to it
        assert list(phases) == ["policy", "env", "bookkeeping", "other"] and min(phases.values()) >= 0
        assert phases["env"] > 0 and phases["policy"] > 0
        rollout_ms = 1000 * r["rollout_s"] / (r["iterations"] * 24)
        assert sum(phases.values()) == pytest.approx(rollout_ms, rel=1e-6)


def test_bench_train_overrides_reach_the_learner_and_the_record(tmp_path):
    out = tmp_path / "train.json"
    argv = ["train", "--device", "cpu", "--num-envs", "2", "--iterations", "1", "--methods", "ppo", "--out", str(out)]
    assert bench.main(argv + ["learner.num_steps_per_env=8", "learner.num_mini_batches=2"]) == 0
    record = json.loads(out.read_text())
    assert record["overrides"] == ["learner.num_steps_per_env=8", "learner.num_mini_batches=2"]
    (row,) = record["results"]
    assert row["samples"] == 8 * 2  # one timed iteration of 8 steps in 2 worlds, not the default 24


def test_bench_profile_times_every_phase_of_the_control_step(tmp_path, capsys):
    out = tmp_path / "profile.json"
    assert bench.main(["profile", "--device", "cpu", "--num-envs", "2", "--steps", "2", "--out", str(out)]) == 0
    (result,) = json.loads(out.read_text())["results"]
    phases = result["ms_per_control_step"]
    assert list(phases) == [
        "policy inference",
        "rmp",
        "joint targets",
        "pd",
        "physics",
        "measurements",
        "rewards",
        "observations",
        "resets",
        "ppo update",
    ]
    assert all(value > 0 for value in phases.values())
    assert sum(result["share"].values()) == pytest.approx(1.0)
    assert result["env_phases_uncaptured_ms"] == pytest.approx(
        sum(v for k, v in phases.items() if k not in ("policy inference", "ppo update"))
    )
    assert "| physics |" in capsys.readouterr().out


def test_control_step_phases_in_order_are_one_step():
    import torch

    from warp_quad.env.config import ActionConfig, EnvConfig
    from warp_quad.env.quadruped import QuadrupedEnv

    def make():
        env = QuadrupedEnv(EnvConfig(num_envs=2, seed=3, action=ActionConfig(mode="ours")), randomize=True)
        env.reset()
        return env

    stepped, phased = make(), make()
    actions = (torch.tensor([[0, 1, 0, 1], [1, 0, 1, 0]]), 0.3 * torch.ones(2, 4, 3))
    names = [name for name, _ in phased.control_step_phases()]
    assert names.count("pd") == names.count("physics") - 1 == phased.cfg.sim.decimation
    for _ in range(3):
        stepped.step(actions)
        phased.load_actions(actions)
        for _name, launch in phased.control_step_phases():
            launch()
    assert torch.equal(stepped.obs, phased.obs) and torch.equal(stepped.reward, phased.reward)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["env", "--device", "tpu"], "unknown device"),
        (["env", "--modes", "fast"], "unknown mode"),
        (["train", "--methods", "sac"], "unknown method"),
        (["train", "env.num_envs=8"], "env.num_envs is set by the command's flags"),
        (["train", "learner.no_such_field=1"], "no_such_field"),
        (["train", "learner.precision=fp8"], "learner.precision"),
        (["train", "--num-envs", "2,64", "learner.num_mini_batches=100"], "num_mini_batches=100 exceeds"),
    ],
)
def test_bench_rejects_bad_arguments(argv, message, capsys):
    assert bench.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_bench_soak_survives_extreme_and_nonfinite_actions_and_its_counters_add_up(tmp_path, capsys):
    out = tmp_path / "soak.json"
    assert (
        bench.main(
            [
                "soak",
                "--device",
                "cpu",
                "--minutes",
                "0.02",
                "--num-envs",
                "2",
                "--phase-steps",
                "60",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    record = json.loads(out.read_text())
    assert record["crashes"] == 0 and all(record["checks"].values())
    assert record["phases"] >= 1 and record["steps"] == sum(p["steps"] for p in record["phase_records"]) > 0
    assert (
        record["injected_nonfinite_actions"] == record["counted_nonfinite_actions"] > 0
    )  # every phase opens with a burst
    assert record["env_steps"] == 2 * record["steps"]
    assert "checks: buffers_finite ok" in capsys.readouterr().out


def test_soak_phase_ending_inside_a_nan_burst_still_finds_every_env_buffer_finite():
    from warp_quad.bench.soak import soak_phase

    phase = soak_phase(0, 2, "cpu", 0, steps=3)  # every phase opens with a burst of non-finite actions
    assert phase["injected_nonfinite_actions"] > 0 and phase["nonfinite_buffers"] == []
    assert all(phase["checks"].values())
