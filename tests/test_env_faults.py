"""Faults the environment must not hide: non-finite actions, out-of-range RMP choices, contact overflows."""

import math
import warnings

import numpy as np
import pytest
import torch

from warp_quad.env import QuadrupedEnv
from warp_quad.env.model import worst_case_contacts

N = 2


@pytest.fixture(scope="module")
def ours_env():
    return QuadrupedEnv(num_envs=N, device="cpu", seed=0, randomize=False, action={"mode": "ours"})


def test_nonfinite_actions_are_counted_per_world_and_applied_as_zero(ours_env):
    env = ours_env
    choice = torch.zeros(N, 4, dtype=torch.long)
    env.reset()
    offsets = torch.zeros(N, 4, 3)
    offsets[0, 1, 2] = math.nan
    offsets[0, 3, 0] = math.inf
    offsets[1, 0, 0] = -math.inf
    env.step((choice, offsets))
    assert env.info["nonfinite_actions"].tolist() == [2, 1]
    assert torch.isfinite(env.obs).all() and torch.isfinite(env.views.joint_target).all()
    # the non-finite components were applied as 0: the same joint targets as an all-zero action
    targets_with_nan = env.views.joint_target.clone()
    env.reset()
    env.step((choice, torch.zeros(N, 4, 3)))
    assert env.info["nonfinite_actions"].tolist() == [0, 0]
    assert torch.allclose(targets_with_nan, env.views.joint_target)


def test_a_nan_world_is_not_driven_like_a_large_negative_one():
    def joint_targets(value):
        env = QuadrupedEnv(num_envs=1, device="cpu", seed=0, randomize=False)
        env.reset()
        env.step(torch.full((1, 4, 3), value))
        return env.views.joint_target.clone()

    assert not torch.allclose(joint_targets(math.nan), joint_targets(-1e9))
    assert torch.allclose(joint_targets(math.nan), joint_targets(0.0))


@pytest.mark.parametrize("bad", [-1, 2, 2**32, 2**40])
def test_choice_ids_outside_the_range_are_refused_on_the_cpu(ours_env, bad):
    choice = torch.zeros(N, 4, dtype=torch.long)
    choice[1, 2] = bad
    with pytest.raises(ValueError, match=rf"RMP choice ids must be in \[0, 2\).*{bad}"):
        ours_env.step((choice, torch.zeros(N, 4, 3)))


def test_default_contact_buffers_hold_the_worst_case_of_the_asset(ours_env):
    contacts, rows = worst_case_contacts(ours_env.solver)
    assert contacts > 32  # the old default: a fallen, tangled robot could overflow it
    assert ours_env.cfg.sim.nconmax >= contacts and ours_env.cfg.sim.njmax >= rows


def _lie_down(env):
    """Trunk at 10 cm, legs at their default angles: the robot lies on the ground, touching it everywhere."""
    q = env.state_0.joint_q.numpy().reshape(env.num_envs, -1).copy()
    q[:, env.layout.root_coord + 2] = 0.1
    env.set_joint_state(q, np.zeros((env.num_envs, env.layout.dofs_per_world)))


def _tiny_mappo_runner(env):
    """A mappo learner of two iterations' budget (2 steps per iteration, tiny networks) on `env`."""
    from warp_quad.learn.config import LearnerConfig, TrainConfig
    from warp_quad.learn.runner import Runner

    cfg = TrainConfig(
        env={"num_envs": N},
        run={"method": "mappo", "max_samples": 2 * N * 2, "progress": False},
        learner=LearnerConfig(
            num_steps_per_env=2,
            num_mini_batches=1,
            num_learning_epochs=1,
            actor_hidden_dims=[8],
            critic_hidden_dims=[8],
        ),
    )
    return Runner(env, cfg)


def test_contact_overflow_is_detected_on_the_device_reported_and_warned_once(monkeypatch):
    # nconmax=1 becomes the 28 contacts of the asset's initial pose (MuJoCo Warp's minimum): a lying robot makes more
    with pytest.warns(UserWarning, match="below this asset's worst case"):
        env = QuadrupedEnv(num_envs=N, device="cpu", seed=0, randomize=False, sim={"nconmax": 1})
    env.reset()
    env.step(torch.zeros(N, 4, 3))
    assert env.info["contact_overflow"].tolist() == [0, 0]  # standing: well within
    _lie_down(env)
    _obs, _state, reward, terminated, _truncated, info = env.step(torch.zeros(N, 4, 3))
    assert all(bits != 0 for bits in info["contact_overflow"].tolist())
    # simulated with contacts dropped: reset like a diverged world, with nothing of it reaching the learner
    assert terminated.all() and int(info["diverged_resets"]) == N and not reward.any()
    env.step(torch.zeros(N, 4, 3))  # the reset worlds stand again, within the buffers, and walk on
    assert env.info["contact_overflow"].tolist() == [0, 0] and int(env.info["diverged_resets"]) == 0

    runner = _tiny_mappo_runner(env)
    real_step = env.step

    def step_lying(actions):
        _lie_down(env)
        return real_step(actions)

    monkeypatch.setattr(env, "step", step_lying)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rows = [runner.iterate(), runner.iterate()]
    assert [row["contact_overflows"] for row in rows] == [2 * N, 2 * N]  # worlds x steps
    assert sum("contact buffers overflowed" in str(w.message) for w in caught) == 1


def test_training_metrics_count_nonfinite_actions_and_warn_once(monkeypatch):
    env = QuadrupedEnv(num_envs=N, device="cpu", seed=0, randomize=False)
    runner = _tiny_mappo_runner(env)
    real_step = env.step

    def step_with_one_nan(actions):
        actions = actions.clone()
        actions.view(N, -1)[0, 0] = math.nan
        return real_step(actions)

    monkeypatch.setattr(env, "step", step_with_one_nan)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rows = [runner.iterate(), runner.iterate()]
    assert [row["nonfinite_actions"] for row in rows] == [2, 2]  # one per step, 2 steps per iteration
    assert sum("non-finite actions" in str(w.message) for w in caught) == 1


@pytest.mark.cuda
def test_choice_ids_outside_the_range_are_counted_and_clamped_inside_the_cuda_graph():
    env = QuadrupedEnv(num_envs=N, device="cuda:0", seed=0, randomize=False, action={"mode": "ours"})
    env.reset()
    offsets = torch.zeros(N, 4, 3, device="cuda:0")
    offsets[1, 0, 0] = math.nan
    choice = torch.ones(N, 4, dtype=torch.long, device="cuda:0")
    choice[0, 1], choice[0, 2], choice[1, 3] = 2**40, 2**32, -1  # 2**32 would wrap to 0 in int32
    for _ in range(3):  # the second step captures the graph, the third replays it
        env.step((choice, offsets))
    assert env._graph is not None
    assert env.info["invalid_choices"].tolist() == [2, 1] and env.info["nonfinite_actions"].tolist() == [0, 1]
    assert env.views.choice.tolist() == [[1, 1, 1, 1], [1, 1, 1, 0]]
    assert env.info["contact_overflow"].tolist() == [0, 0] and bool(torch.isfinite(env.obs).all())
