"""Multi-head actor (shared and per-agent parameters), centralised critic, agent-id input."""

import pytest
import torch

from warp_quad.learn.config import ConfigError, LearnerConfig
from warp_quad.learn.networks import ActorCritic, MultiHeadActor, PolicySpec, StackedLinear, agent_id_column


def test_stacked_linear_equals_one_linear_layer_per_agent():
    torch.manual_seed(0)
    layer = StackedLinear(4, 5, 3)
    torch.nn.init.normal_(layer.bias)
    x = torch.randn(7, 4, 5)
    y = layer(x)
    for a in range(4):
        torch.testing.assert_close(y[:, a], x[:, a] @ layer.weight[a] + layer.bias[a])


def test_per_agent_actor_agents_are_independent():
    torch.manual_seed(0)
    actor = MultiHeadActor(4, in_dim=6, num_choices=2, action_dim=3, hidden_dims=[16, 16], shared=False)
    obs = torch.randn(5, 4, 6)
    before = actor(obs)
    with torch.no_grad():  # change only agent 2's weights
        for module in actor.modules():
            if isinstance(module, StackedLinear):
                module.weight[2].add_(1.0)
    after = actor(obs)
    for a in (0, 1, 3):
        assert torch.equal(before.mean[:, a], after.mean[:, a]) and torch.equal(before.logits[:, a], after.logits[:, a])
    assert not torch.allclose(before.mean[:, 2], after.mean[:, 2])
    assert actor.log_std().shape == (4, 3)


def test_shared_actor_shapes_and_parameters_shared():
    torch.manual_seed(0)
    actor = MultiHeadActor(4, in_dim=6, num_choices=2, action_dim=3, hidden_dims=[16], shared=True, init_noise_std=0.5)
    obs = torch.randn(5, 4, 6)
    obs[:, 1] = obs[:, 0]
    dist = actor(obs)
    assert dist.logits.shape == (5, 4, 2) and dist.mean.shape == (5, 4, 3) and dist.std.shape == (5, 4, 3)
    assert torch.equal(dist.mean[:, 0], dist.mean[:, 1])  # same input, same weights -> same output
    torch.testing.assert_close(dist.std, torch.full((5, 4, 3), 0.5))
    # initial policy: near-uniform choice and near-zero mean (small output gain)
    assert dist.mean.abs().max() < 0.1 and (dist.logits.softmax(-1) - 0.5).abs().max() < 0.05


def test_continuous_only_actor_has_no_choice_head():
    actor = MultiHeadActor(1, in_dim=8, num_choices=0, action_dim=12, hidden_dims=[8])
    dist = actor(torch.randn(3, 1, 8))
    assert dist.logits is None and dist.mean.shape == (3, 1, 12)


def test_agent_id_detection_and_appending():
    obs = torch.randn(6, 4, 5)
    assert agent_id_column(obs) is None
    with_id = torch.cat([obs, torch.eye(4).expand(6, 4, 4)], dim=-1)
    assert agent_id_column(with_id) == 5
    in_the_middle = torch.cat(
        [obs[..., :2], torch.eye(4).expand(6, 4, 4), obs[..., 2:]], dim=-1
    )  # like the env's columns 31-34
    assert agent_id_column(in_the_middle) == 2
    wrong = with_id.clone()
    wrong[3, 1, -4:] = torch.tensor([0.0, 0.0, 1.0, 0.0])
    assert agent_id_column(wrong) is None

    policy = ActorCritic(
        PolicySpec(
            4,
            5,
            7,
            num_choices=2,
            action_dim=3,
            num_values=1,
            actor_hidden_dims=[8],
            critic_hidden_dims=[8],
            append_agent_id=True,
        )
    )
    actor_input = policy.actor_input(obs)
    assert actor_input.shape == (6, 4, 9) and agent_id_column(actor_input) == 5
    assert policy.values(policy.critic_input(torch.randn(6, 7))).shape == (6, 4)  # team value broadcast


def test_actor_input_normalises_with_running_statistics():
    policy = ActorCritic(
        PolicySpec(2, 3, 4, num_choices=0, action_dim=3, num_values=2, actor_hidden_dims=[8], critic_hidden_dims=[8])
    )
    obs = torch.randn(100, 2, 3) * 5 + 2
    normalized = policy.actor_input(obs, update_stats=True)
    torch.testing.assert_close(normalized.reshape(-1, 3).mean(0), torch.zeros(3), atol=1e-4, rtol=0)
    # without update_stats the statistics stay put
    count = policy.obs_normalizer.count.item()
    policy.actor_input(obs * 10)
    assert policy.obs_normalizer.count.item() == count


def _push_std(actor: MultiHeadActor, direction: float, steps: int = 300) -> torch.Tensor:
    """Adam on +-entropy of the Gaussian head alone: the gradient a runaway entropy bonus (or a collapse) gives."""
    optimizer = torch.optim.Adam([actor.std_param], lr=0.1)
    obs = torch.randn(8, 4, 6)
    for _ in range(steps):
        loss = -direction * actor(obs).continuous_entropy().mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return actor(obs).std


@pytest.mark.parametrize("shared", [True, False])
def test_bounded_std_starts_at_its_initial_value_and_never_leaves_its_bounds(shared):
    torch.manual_seed(0)
    actor = MultiHeadActor(
        4,
        in_dim=6,
        num_choices=2,
        action_dim=3,
        hidden_dims=[16],
        shared=shared,
        init_noise_std=1.0,
        std_mode="bounded",
        min_std=0.05,
        max_std=1.2,
    )
    torch.testing.assert_close(actor(torch.randn(2, 4, 6)).std, torch.ones(2, 4, 3))
    up = _push_std(actor, +1.0)
    assert up.max() <= 1.2 + 1e-6 and up.min() > 1.15  # pushed to the top bound, not past it
    down = _push_std(actor, -1.0, steps=600)
    assert down.min() >= 0.05 - 1e-7 and down.max() < 0.06


def test_free_std_runs_away_under_the_same_gradient():
    torch.manual_seed(0)
    actor = MultiHeadActor(4, in_dim=6, num_choices=2, action_dim=3, hidden_dims=[16], std_mode="free")
    assert _push_std(actor, +1.0).min() > 100.0  # the behaviour the bound removes (std 1 -> e^30)


def test_legacy_log_std_parameter_loads_into_a_free_actor():
    old = MultiHeadActor(4, in_dim=6, num_choices=2, action_dim=3, hidden_dims=[16], std_mode="free")
    state = old.state_dict()
    state["log_std"] = state.pop("std_param").fill_(0.3)  # what checkpoints before the std modes held
    new = MultiHeadActor(4, in_dim=6, num_choices=2, action_dim=3, hidden_dims=[16], std_mode="free")
    new.load_state_dict(state)
    torch.testing.assert_close(new.log_std(), torch.full((1, 3), 0.3))


def test_the_actor_takes_the_learners_std_default_and_its_check():
    assert (
        MultiHeadActor(4, in_dim=6, num_choices=2, action_dim=3, hidden_dims=[16]).std_mode == LearnerConfig().std_mode
    )
    assert ActorCritic(PolicySpec(4, 6, 7, 2, 3, 1, [8], [8])).actor.std_mode == "free"
    with pytest.raises(ConfigError, match="min_std < initial std < max_std"):
        LearnerConfig(std_mode="bounded", distribution="gaussian", init_noise_std=2.0, max_std=1.2)
    with pytest.raises(ConfigError, match="learner.std_mode must be one of bounded, free"):
        LearnerConfig(std_mode="clamped")


def test_stored_policy_specs_build_the_std_they_were_trained_with():
    from pathlib import Path

    from warp_quad.learn.checkpoint import load_checkpoint, policy_from_checkpoint
    from warp_quad.learn.networks import build_policy

    spec = PolicySpec(4, 6, 7, 2, 3, 1, [8], [8]).to_dict()
    del spec["std_mode"], spec["action_bound"]  # a checkpoint from before the std modes and the tanh head
    legacy = build_policy(spec, "cpu").actor
    assert (legacy.std_mode, legacy.action_bound) == ("free", None)
    committed = Path(__file__).resolve().parents[1] / "results/gpu_h200_2026-12-15/table1/walk2_ours_seed0/policy.pt"
    stored = load_checkpoint(committed)["policy_spec"]
    policy, _, _ = policy_from_checkpoint(committed)
    assert policy.actor.std_mode == stored["std_mode"] == "bounded" and policy.actor.action_bound is None
    assert policy.spec.to_dict() == {**stored, "action_bound": None}
