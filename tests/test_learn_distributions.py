"""The hybrid action distribution against torch.distributions."""

import math

import pytest
import torch
from torch.distributions import Categorical, Independent, Normal, kl_divergence

from warp_quad.learn.distributions import HybridDistribution


def _random_params(n=5, a=4, k=3, c=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    logits = torch.randn(n, a, k, generator=g) * 2.0
    mean = torch.randn(n, a, c, generator=g)
    std = torch.rand(n, a, c, generator=g) + 0.2
    return logits, mean, std


def test_joint_log_prob_is_categorical_plus_gaussian_log_prob():
    logits, mean, std = _random_params()
    dist = HybridDistribution(logits, mean, std)
    choice = torch.randint(0, 3, (5, 4))
    action = torch.randn(5, 4, 3)
    expected = Categorical(logits=logits).log_prob(choice) + Independent(Normal(mean, std), 1).log_prob(action)
    torch.testing.assert_close(dist.log_prob(choice, action), expected)
    torch.testing.assert_close(dist.choice_log_prob(choice), Categorical(logits=logits).log_prob(choice))


def test_entropies_per_head_match_torch_distributions():
    logits, mean, std = _random_params(seed=1)
    dist = HybridDistribution(logits, mean, std)
    torch.testing.assert_close(dist.choice_entropy(), Categorical(logits=logits).entropy())
    torch.testing.assert_close(dist.continuous_entropy(), Independent(Normal(mean, std), 1).entropy())
    torch.testing.assert_close(dist.entropy(), dist.choice_entropy() + dist.continuous_entropy())


def test_kl_matches_torch_kl_divergence():
    old_logits, old_mean, old_std = _random_params(seed=2)
    logits, mean, std = _random_params(seed=3)
    dist = HybridDistribution(logits, mean, std)
    expected = kl_divergence(Categorical(logits=old_logits), Categorical(logits=logits)) + kl_divergence(
        Independent(Normal(old_mean, old_std), 1), Independent(Normal(mean, std), 1)
    )
    torch.testing.assert_close(dist.kl_from(old_logits, old_mean, old_std), expected)
    assert torch.allclose(dist.kl_from(logits, mean, std), torch.zeros(5, 4), atol=1e-6)


def test_continuous_only_mode_has_no_choice_head():
    _, mean, std = _random_params(seed=4)
    dist = HybridDistribution(None, mean, std)
    choice, action = dist.sample()
    assert choice is None and action.shape == (5, 4, 3)
    torch.testing.assert_close(dist.log_prob(None, action), Independent(Normal(mean, std), 1).log_prob(action))
    assert torch.equal(dist.choice_entropy(), torch.zeros(5, 4))


def test_single_agent_twelve_dim_mode():
    g = torch.Generator().manual_seed(5)
    mean, std = torch.randn(7, 1, 12, generator=g), torch.rand(1, 12, generator=g) + 0.1
    dist = HybridDistribution(None, mean, std)  # std broadcast as from a state-independent log-std
    action = torch.randn(7, 1, 12)
    expected = Independent(Normal(mean, std.expand_as(mean)), 1).log_prob(action)
    torch.testing.assert_close(dist.log_prob(None, action), expected)
    assert dist.log_prob(None, action).shape == (7, 1)


def test_log_prob_without_choice_raises_when_head_exists():
    logits, mean, std = _random_params()
    with pytest.raises(ValueError, match="choice head"):
        HybridDistribution(logits, mean, std).log_prob(None, mean)


def test_sampling_frequencies_and_moments_match_the_distribution():
    torch.manual_seed(0)
    logits = torch.tensor([[0.0, 1.0, -1.0]]).expand(40000, 3)
    mean = torch.tensor([[0.5, -1.0]]).expand(40000, 2)
    std = torch.tensor([0.3, 2.0])
    choice, action = HybridDistribution(logits, mean, std).sample()
    frequency = torch.bincount(choice, minlength=3).float() / choice.numel()
    probs = torch.softmax(logits[0], dim=0)
    assert torch.allclose(frequency, probs, atol=0.01)  # 5 sigma ~ 0.012 at the largest p
    assert torch.allclose(action.mean(0), mean[0], atol=0.05)
    assert torch.allclose(action.std(0), std, rtol=0.03)


def test_a_seeded_generator_repeats_its_draws_and_leaves_the_global_rng_alone():
    logits, mean, std = _random_params(n=200, seed=4)
    dist = HybridDistribution(logits, mean, std)
    state = torch.get_rng_state()
    draws = []
    for _ in range(2):
        generator = torch.Generator().manual_seed(11)
        draws.append((dist.sample_choice(generator), dist.sample_continuous(generator)))
    assert torch.equal(draws[0][0], draws[1][0]) and torch.equal(draws[0][1], draws[1][1])
    assert torch.equal(torch.get_rng_state(), state)  # evaluate's draws never move training's global stream
    other = torch.Generator().manual_seed(12)
    assert not torch.equal(dist.sample_continuous(other), draws[0][1])
    # the global-RNG path is the one sample() takes: the same stream as before the split
    torch.manual_seed(3)
    choice, action = dist.sample()
    torch.manual_seed(3)
    assert torch.equal(dist.sample_choice(), choice) and torch.equal(dist.sample_continuous(), action)


def test_mode_is_argmax_and_mean():
    logits, mean, std = _random_params()
    choice, action = HybridDistribution(logits, mean, std).mode()
    assert torch.equal(choice, logits.argmax(-1)) and torch.equal(action, mean)
    assert math.isclose(
        float(HybridDistribution(logits, mean, std).entropy().mean()),
        float((Categorical(logits=logits).entropy() + Independent(Normal(mean, std), 1).entropy()).mean()),
        rel_tol=1e-6,
    )
