"""tools/eval_curve.py: a run's checkpoints evaluated in one rollout, each on its own block of worlds."""

import dataclasses
import json

import pytest
import torch
from test_bad_inputs import TINY

from warp_quad import train
from warp_quad.eval.engine import rollout_first_episodes
from warp_quad.eval.rollout import load_policy, make_eval_env

EPISODES, SECONDS, SEED = 2, 0.4, 3


def trained(tmp_path_factory, method: str):
    run = tmp_path_factory.mktemp("curve") / method
    command = ["--run-dir", str(run), *TINY, "--method", method, "--max-samples", "24", "learner.save_interval=1"]
    assert train.main(command) == 0
    return run


@pytest.fixture(scope="module")
def three_checkpoints(tmp_path_factory):
    return trained(tmp_path_factory, "ours")  # actions (RMP choice, joint offsets)


@pytest.fixture(scope="module")
def three_ppo_checkpoints(tmp_path_factory):
    return trained(tmp_path_factory, "ppo")  # one joint-offset tensor from the critic-state input


def alone(path, world_offset: int) -> dict:
    """One checkpoint evaluated by itself on the worlds world_offset ... world_offset + EPISODES - 1."""
    policy = load_policy(path, "cpu")
    policy = dataclasses.replace(policy, env_config=dataclasses.replace(policy.env_config, world_offset=world_offset))
    env = make_eval_env(policy, num_envs=EPISODES, device="cpu", seed=SEED, randomize=True, episode_seconds=SECONDS)
    torch.manual_seed(SEED)
    return rollout_first_episodes(env, policy.make_act(env), False)


@pytest.mark.parametrize("fixture", ["three_checkpoints", "three_ppo_checkpoints"])
def test_each_checkpoint_scores_as_it_would_alone_on_its_block_of_worlds(load_tool, request, fixture):
    run = request.getfixturevalue(fixture)
    curve = load_tool("eval_curve")
    paths = curve.checkpoints(run, 1)
    assert len(paths) == 3
    result = curve.evaluate_run(run, EPISODES, "cpu", SEED, 1, batch=64, episode_seconds=SECONDS)
    rows = {row["checkpoint"]: row for row in result["curve"]}
    assert [row["checkpoint"] for row in result["curve"]] == [p.name for p in paths]  # in training order
    numbers = ("success", "tracking_success", "planar_com_dev_m", "com_abs_dev_m", "mean_episode_length")
    # the last checkpoint drives the first block (the final evaluation's worlds), the others the blocks after it
    for block, path in enumerate([paths[-1], *paths[:-1]]):
        expected = curve.score(alone(path, block * EPISODES))
        for key in numbers:
            assert rows[path.name][key] == pytest.approx(expected[key]), (path.name, key)
        assert rows[path.name]["episodes"] == EPISODES
    deviations = [row["planar_com_dev_m"] for row in result["curve"]]
    assert len(set(deviations)) == len(deviations)  # the blocks really are different worlds and policies


def test_checkpoints_beyond_the_batch_go_to_another_rollout(load_tool, three_checkpoints):
    curve = load_tool("eval_curve")
    paths = curve.checkpoints(three_checkpoints, 1)
    args = [str(three_checkpoints), "--episodes", str(EPISODES), "--device", "cpu", "--seed", str(SEED)]
    assert curve.main([*args, "--batch", "2", "--episode-seconds", str(SECONDS)]) == 0
    written = json.loads((three_checkpoints / "eval" / f"curve_seed{SEED}.json").read_text())
    rows = {row["checkpoint"]: row for row in written["curve"]}
    # rollout 1: the last checkpoint, then the first; rollout 2: the second, on that rollout's first block
    expected = curve.score(alone(paths[1], 0))
    assert rows[paths[1].name]["planar_com_dev_m"] == pytest.approx(expected["planar_com_dev_m"])
    assert rows[paths[0].name]["planar_com_dev_m"] == pytest.approx(
        curve.score(alone(paths[0], EPISODES))["planar_com_dev_m"]
    )


def test_bad_counts_exit_2_with_one_line(load_tool, three_checkpoints, capsys):
    curve = load_tool("eval_curve")
    for flag in ("--episodes", "--every", "--batch"):
        with pytest.raises(SystemExit) as exit_info:
            curve.main([str(three_checkpoints), flag, "0"])
        assert exit_info.value.code == 2
        assert f"{flag} must be at least 1" in capsys.readouterr().err
