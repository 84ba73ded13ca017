"""Checkpoints: bit-exact resume on the toy env, atomic files, clear errors for missing / corrupt files."""

import csv
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from warp_quad.learn.checkpoint import (
    CheckpointError,
    export_policy,
    from_saveable,
    load_checkpoint,
    policy_from_checkpoint,
    save_checkpoint,
    to_saveable,
)
from warp_quad.learn.config import LearnerConfig, TrainConfig
from warp_quad.learn.runner import Runner

sys.path.insert(0, str(Path(__file__).parent))
from toy_env import ToyTeamEnv  # noqa: E402

N, T = 8, 6
TIMING_COLUMNS = {"wall_time", "samples_per_s", "rollout_time", "update_time"}


def _config(run_dir, iterations, method="ours"):
    return TrainConfig(
        env={"num_envs": N, "seed": 3},
        run={"method": method, "max_samples": N * T * iterations, "run_dir": str(run_dir), "progress": False},
        learner=LearnerConfig(
            num_steps_per_env=T,
            num_mini_batches=2,
            num_learning_epochs=2,
            actor_hidden_dims=[16],
            critic_hidden_dims=[16],
            save_interval=2,
        ),
    )


def _rows(path):
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in csv.DictReader(f)]


@pytest.mark.parametrize("method", ["ours", "ppo"])
def test_resume_continues_bit_exactly(method, tmp_path):
    straight = Runner(ToyTeamEnv(num_envs=N, seed=1), _config(tmp_path / "straight", 4, method))
    straight.learn()
    checkpoint = tmp_path / "straight" / "checkpoints" / "iter_000002.pt"
    assert checkpoint.exists() and (tmp_path / "straight" / "checkpoints" / "latest.pt").exists()

    resumed = Runner(
        ToyTeamEnv(num_envs=N, seed=99), _config(tmp_path / "resumed", 4, method)
    )  # other env seed: state comes from the checkpoint
    resumed.load(checkpoint)
    assert (resumed.iteration, resumed.samples) == (2, 2 * N * T)
    resumed.learn()

    for (name, a), (_, b) in zip(straight.policy.state_dict().items(), resumed.policy.state_dict().items()):
        assert torch.equal(a, b), f"policy tensor {name} differs after resume"
    assert straight.alg.learning_rate == resumed.alg.learning_rate
    assert torch.equal(straight.alg.value_normalizer.running_mean, resumed.alg.value_normalizer.running_mean)
    opt_a, opt_b = straight.alg.optimizer.state_dict()["state"], resumed.alg.optimizer.state_dict()["state"]
    assert all(torch.equal(opt_a[k]["exp_avg_sq"], opt_b[k]["exp_avg_sq"]) for k in opt_a)
    assert torch.equal(straight.env.offset, resumed.env.offset)
    assert _rows(tmp_path / "straight" / "metrics.csv")[2:] == _rows(tmp_path / "resumed" / "metrics.csv")


def test_latest_is_a_byte_copy_of_the_newest_checkpoint_and_the_saves_are_counted(tmp_path):
    runner = Runner(ToyTeamEnv(num_envs=N), _config(tmp_path / "run", 4))
    runner.learn()
    checkpoints = tmp_path / "run" / "checkpoints"
    assert sorted(p.name for p in checkpoints.iterdir()) == ["iter_000002.pt", "iter_000004.pt", "latest.pt"]
    assert (checkpoints / "latest.pt").read_bytes() == (checkpoints / "iter_000004.pt").read_bytes()
    assert load_checkpoint(checkpoints / "latest.pt")["iteration"] == 4
    assert runner.checkpoint_count == 2 and runner.checkpoint_seconds > 0


def test_resume_in_the_same_run_dir_keeps_one_row_per_iteration(tmp_path):
    runner = Runner(ToyTeamEnv(num_envs=N), _config(tmp_path / "run", 4))
    runner.learn()
    again = Runner(ToyTeamEnv(num_envs=N), _config(tmp_path / "run", 6))
    again.load(tmp_path / "run" / "checkpoints" / "iter_000002.pt")
    again.learn()
    iterations = [int(r["iteration"]) for r in _rows(tmp_path / "run" / "metrics.csv")]
    assert iterations == [1, 2, 3, 4, 5, 6]
    assert (tmp_path / "run" / "config.yaml").exists() and list((tmp_path / "run").glob("events.out.tfevents.*"))


def test_policy_from_checkpoint_reproduces_the_trained_policy(tmp_path):
    runner = Runner(ToyTeamEnv(num_envs=N), _config(tmp_path / "run", 2))
    runner.learn()
    policy, view, config = policy_from_checkpoint(tmp_path / "run" / "checkpoints" / "latest.pt")
    assert config["run"]["method"] == "ours" and view.num_choices == 2
    obs, state = ToyTeamEnv(num_envs=N, seed=5).reset()
    choice, move = policy.act_inference(view.actor_obs(obs, state))
    expected_choice, expected_move = runner.policy.act_inference(view.actor_obs(obs, state))
    assert torch.equal(choice, expected_choice) and torch.equal(move, expected_move)


def test_exported_policy_is_small_acts_like_the_checkpoint_and_cannot_be_resumed(tmp_path):
    runner = Runner(ToyTeamEnv(num_envs=N, seed=1), _config(tmp_path / "run", 2))
    runner.learn()
    full = runner.save(tmp_path / "full.pt")
    exported = export_policy(full, tmp_path / "policy.pt")
    assert exported.stat().st_size < full.stat().st_size / 2
    (policy_a, view_a, _), (policy_b, view_b, config) = policy_from_checkpoint(full), policy_from_checkpoint(exported)
    obs = torch.randn(5, 4, policy_a.obs_dim)
    choice_a, action_a = policy_a.act_inference(obs)
    choice_b, action_b = policy_b.act_inference(obs)
    assert torch.equal(choice_a, choice_b) and torch.equal(action_a, action_b) and vars(view_a) == vars(view_b)
    assert config["env"]["seed"] == 3 and load_checkpoint(exported)["samples"] == runner.samples
    with pytest.raises(CheckpointError, match="exported policy"):
        Runner(ToyTeamEnv(num_envs=N, seed=1), _config(tmp_path / "again", 4)).load(exported)


def test_an_actor_only_policy_is_half_the_size_and_acts_the_same(tmp_path):
    runner = Runner(ToyTeamEnv(num_envs=N, seed=1), _config(tmp_path / "run", 2))
    runner.learn()
    full = runner.save(tmp_path / "full.pt")
    policy_file = export_policy(full, tmp_path / "policy.pt")
    actor_file = export_policy(policy_file, tmp_path / "actor.pt", actor_only=True)  # from a policy file too
    payload = load_checkpoint(actor_file)
    assert payload["actor_only"] and payload["exported_from"] == str(full)
    assert not any(key.startswith(("critic.", "state_normalizer.")) for key in payload["algorithm"]["policy"])
    assert actor_file.stat().st_size < 0.75 * policy_file.stat().st_size
    (policy_a, _, _), (policy_b, _, _) = policy_from_checkpoint(full), policy_from_checkpoint(actor_file)
    obs = torch.randn(5, 4, policy_a.obs_dim)
    assert all(torch.equal(a, b) for a, b in zip(policy_a.act_inference(obs), policy_b.act_inference(obs)))
    del payload["algorithm"]["policy"]["actor.mean_head.weight"]
    broken = save_checkpoint(tmp_path / "broken.pt", payload)
    with pytest.raises(CheckpointError, match="actor.mean_head.weight"):
        policy_from_checkpoint(broken)


def test_missing_checkpoint_names_the_path(tmp_path):
    runner = Runner(ToyTeamEnv(num_envs=N), _config(tmp_path / "run", 2))
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        runner.load(tmp_path / "nope.pt")


@pytest.mark.parametrize("content", [b"", b"not a checkpoint at all", b"PK\x03\x04garbage"])
def test_corrupt_checkpoint_gives_clear_error(tmp_path, content):
    path = tmp_path / "bad.pt"
    path.write_bytes(content)
    with pytest.raises(CheckpointError, match="bad.pt.*corrupt"):
        load_checkpoint(path)


def test_truncated_and_foreign_checkpoints_are_rejected(tmp_path):
    runner = Runner(ToyTeamEnv(num_envs=N), _config(tmp_path / "run", 2))
    runner.learn()
    good = (tmp_path / "run" / "checkpoints" / "latest.pt").read_bytes()
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good[: len(good) // 2])
    with pytest.raises(CheckpointError, match="truncated.pt"):
        load_checkpoint(truncated)
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(CheckpointError, match="not a warp_quad learner checkpoint"):
        load_checkpoint(foreign)
    other_method = Runner(ToyTeamEnv(num_envs=N), _config(tmp_path / "other", 2, method="mappo"))
    with pytest.raises(CheckpointError, match="different policy|method"):
        other_method.load(tmp_path / "run" / "checkpoints" / "latest.pt")


def test_atomic_save_leaves_no_temp_files_and_numpy_round_trips(tmp_path):
    state = {
        "rng": np.random.RandomState(0).get_state(),
        "array": np.arange(6, dtype=np.float32).reshape(2, 3),
        "x": np.int64(3),
    }
    back = from_saveable(to_saveable(state))
    assert (
        back["rng"][0] == "MT19937"
        and np.array_equal(back["rng"][1], state["rng"][1])
        and back["rng"][1].dtype == np.uint32
    )
    assert np.array_equal(back["array"], state["array"]) and back["x"] == 3
    path = save_checkpoint(
        tmp_path / "c.pt", {"config": {}, "iteration": 0, "samples": 0, "algorithm": {}, "rng": state, "runner": {}}
    )
    assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]
    assert np.array_equal(load_checkpoint(path)["rng"]["rng"][1], state["rng"][1])
