"""MAPPO: one update reduces the loss on a fixed batch; truncation bootstrap; method views."""

import sys
from pathlib import Path

import pytest
import torch

from warp_quad.learn.config import LearnerConfig
from warp_quad.learn.mappo import MAPPO
from warp_quad.learn.methods import method_view
from warp_quad.learn.networks import ActorCritic, PolicySpec

sys.path.insert(0, str(Path(__file__).parent))
from toy_env import ToyTeamEnv  # noqa: E402


def _algorithm(num_choices=2, N=16, T=8, A=4, **overrides):
    settings = dict(
        num_steps_per_env=T,
        num_mini_batches=2,
        num_learning_epochs=4,
        schedule="fixed",
        learning_rate=3e-3,
        actor_hidden_dims=[32],
        critic_hidden_dims=[32],
    )
    cfg = LearnerConfig(**{**settings, **overrides})
    policy = ActorCritic(
        PolicySpec(A, 5, 6, num_choices, 3, 1, cfg.actor_hidden_dims, cfg.critic_hidden_dims, append_agent_id=True)
    )
    return MAPPO(policy, cfg, N, "cpu")


def _fixed_rollout(alg, seed=0):
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    N = alg.storage.num_envs
    for _ in range(alg.cfg.num_steps_per_env):
        obs, state = torch.randn(N, 4, 5, generator=g), torch.randn(N, 6, generator=g)
        alg.act(obs, state)
        reward = obs[..., 0] + 0.5 * torch.randn(N, 4, generator=g)  # reward depends on the observation
        done = torch.rand(N, generator=g) < 0.1
        alg.process_env_step(reward, done, torch.zeros(N, dtype=torch.bool), torch.randn(N, 6, generator=g))
    alg.compute_returns(torch.randn(N, 6, generator=g))


def _full_batch_losses(alg):
    batch = alg.normalized_targets(next(alg.storage.mini_batches(1, 1)))
    with torch.no_grad():
        return {k: v.item() for k, v in alg.losses(batch).items()}


def test_one_update_reduces_the_loss_on_a_fixed_batch():
    for num_choices in (2, 0):  # ours (hybrid) and mappo (continuous)
        alg = _algorithm(num_choices)
        _fixed_rollout(alg)
        alg.prepare_update()
        before = _full_batch_losses(alg)
        metrics = alg.optimize()
        after = _full_batch_losses(alg)
        assert abs(before["surrogate_loss"]) < 1e-5  # ratio = 1 and standardised advantages: -mean(adv) = 0
        assert after["surrogate_loss"] < before["surrogate_loss"] - 0.01
        assert after["value_loss"] < before["value_loss"]
        assert after["loss"] < before["loss"]
        assert after["kl"] > 0 and metrics["learning_rate"] == 3e-3


def test_truncated_steps_bootstrap_with_terminal_state_value_and_terminated_do_not():
    alg = _algorithm(N=3, T=1, normalize_values=False)
    obs, state = torch.randn(3, 4, 5), torch.randn(3, 6)
    alg.act(obs, state)
    terminal_state = torch.randn(3, 6)
    terminated = torch.tensor([True, False, True])
    truncated = torch.tensor([False, True, True])  # world 2: fell at the time limit -> a failure
    alg.process_env_step(torch.zeros(3, 4), terminated, truncated, terminal_state)
    expected = alg.policy.values(alg.policy.critic_input(terminal_state))
    bootstrap = alg.storage.bootstrap_values[0]
    assert torch.equal(bootstrap[0], torch.zeros(4)) and torch.equal(bootstrap[2], torch.zeros(4))
    torch.testing.assert_close(bootstrap[1], expected[1])


def test_adaptive_schedule_lowers_the_learning_rate_when_kl_is_large():
    alg = _algorithm(schedule="adaptive", desired_kl=1e-6)
    _fixed_rollout(alg)
    metrics = alg.update()
    assert metrics["learning_rate"] < 3e-3 and metrics["learning_rate"] >= alg.cfg.min_learning_rate
    assert alg.optimizer.param_groups[0]["lr"] == metrics["learning_rate"]


def test_method_views_shape_actions_and_rewards():
    env = ToyTeamEnv(num_envs=5)
    reward = torch.arange(20.0).view(5, 4)
    ours = method_view("ours", env)
    assert (ours.num_agents, ours.num_choices, ours.action_dim, ours.num_values) == (4, 2, 3, 1)
    torch.testing.assert_close(ours.agent_rewards(reward), reward.sum(-1, keepdim=True).expand(5, 4))
    choice, move = torch.zeros(5, 4, dtype=torch.long), torch.randn(5, 4, 3)
    assert ours.env_actions(choice, move)[0] is choice
    mappo = method_view("mappo", env, reward_mode="agent")
    assert mappo.num_choices == 0 and mappo.num_values == 4 and torch.equal(mappo.agent_rewards(reward), reward)
    assert mappo.env_actions(None, move) is move
    ppo = method_view("ppo", env)
    assert (ppo.num_agents, ppo.obs_dim, ppo.action_dim, ppo.num_choices) == (1, env.state_dim, 12, 0)
    obs, state = env.reset()
    assert ppo.actor_obs(obs, state).shape == (5, 1, env.state_dim)
    flat = ppo.env_actions(None, move.reshape(5, 1, 12))
    assert flat.shape == (5, 12) and torch.equal(flat.view(5, 4, 3), move)
    torch.testing.assert_close(ppo.agent_rewards(reward), reward.sum(-1, keepdim=True))
    try:
        method_view("sac", env)
    except ValueError as e:
        assert "ours, mappo, ppo" in str(e)
    else:
        raise AssertionError("unknown method accepted")


def test_graph_update_is_ignored_on_the_cpu():
    eager, asked = _algorithm(graph_update=False), _algorithm()  # the default asks for the graphed step
    asked.policy.load_state_dict(eager.policy.state_dict())
    assert not asked.graph_update  # a CUDA-only option: the CPU path stays the eager one
    metrics = []
    for alg in (eager, asked):  # the same rollout and shuffles for both
        _fixed_rollout(alg)
        alg.prepare_update()
        metrics.append(alg.optimize())
    assert metrics[0] == metrics[1]
    for a, b in zip(eager.policy.parameters(), asked.policy.parameters()):
        assert torch.equal(a, b)


def test_graph_act_is_ignored_on_the_cpu():
    eager, asked = _algorithm(graph_act=False), _algorithm()  # the default asks for the graphed policy step
    asked.policy.load_state_dict(eager.policy.state_dict())
    assert not asked.graph_act  # a CUDA-only option: the CPU acts eagerly
    for alg in (eager, asked):
        _fixed_rollout(alg)
    assert asked.graphed_act is None
    for name in ("actor_inputs", "actions", "log_probs", "values"):
        assert torch.equal(getattr(asked.storage, name), getattr(eager.storage, name)), name


def test_a_decaying_continuous_entropy_bonus_falls_linearly_to_zero_and_weighs_the_loss():
    alg = _algorithm(entropy_coef_continuous=0.02, entropy_decay_samples=1000.0)
    assert [alg.continuous_entropy_coef_at(n) for n in (0, 250, 1000, 5000)] == pytest.approx([0.02, 0.015, 0.0, 0.0])
    _fixed_rollout(alg)
    alg.prepare_update()
    losses = {}
    for samples in (0, 500, 1000):
        assert alg.set_training_samples(samples) == pytest.approx(alg.continuous_entropy_coef_at(samples))
        losses[samples] = _full_batch_losses(alg)
    entropy = losses[0]["entropy_continuous"]  # the same batch and weights: only the bonus's weight changed
    assert losses[1000]["loss"] - losses[0]["loss"] == pytest.approx(0.02 * entropy, rel=1e-4)
    assert losses[1000]["loss"] - losses[500]["loss"] == pytest.approx(0.01 * entropy, rel=1e-4)
    constant = _algorithm(entropy_coef_continuous=0.02)  # no decay: the weight stays, whatever the samples
    assert constant.set_training_samples(10**9) == 0.02 and constant._continuous_entropy_coef() == 0.02
