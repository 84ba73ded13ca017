"""The tanh-squashed Gaussian head and the device-side learning-rate rule."""

import math

import pytest
import torch
from torch.distributions import AffineTransform, Normal, TanhTransform, TransformedDistribution

from warp_quad.learn.config import LearnerConfig
from warp_quad.learn.distributions import HybridDistribution, tanh_log_jacobian
from warp_quad.learn.mappo import adapt_learning_rate
from warp_quad.learn.networks import MultiHeadActor

BOUND = 2.0


def _squashed_reference(mean, std, bound):
    """torch.distributions' tanh-then-scale transform of a diagonal Normal (per component)."""
    return TransformedDistribution(Normal(mean, std), [TanhTransform(), AffineTransform(0.0, bound)])


def test_log_prob_matches_torch_transformed_distribution():
    torch.manual_seed(0)
    mean, std = torch.randn(6, 4, 3, dtype=torch.float64), torch.rand(6, 4, 3, dtype=torch.float64) + 0.3
    dist = HybridDistribution(None, mean, std, bound=BOUND)
    _, u = dist.sample()
    expected = _squashed_reference(mean, std, BOUND).log_prob(BOUND * torch.tanh(u)).sum(-1)
    torch.testing.assert_close(dist.log_prob(None, u), expected, rtol=1e-9, atol=1e-9)


def test_log_jacobian_is_finite_and_exact_at_the_bounds():
    u = torch.tensor([-60.0, -20.0, 0.0, 20.0, 60.0], dtype=torch.float64)
    log_j = tanh_log_jacobian(u, BOUND)
    assert torch.isfinite(log_j).all()  # log(1 - tanh(u)^2) in plain arithmetic is log(0) = -inf here
    # asymptote: 1 - tanh^2 = 4 e^{-2|u|} (1 + O(e^{-2|u|}))
    torch.testing.assert_close(log_j[[0, -1]], math.log(BOUND) + math.log(4.0) - 2.0 * u[[0, -1]].abs())
    torch.testing.assert_close(log_j[2], torch.tensor(math.log(BOUND), dtype=torch.float64))
    assert torch.isinf(torch.log(1 - torch.tanh(u[[1, 3]]) ** 2)).all()  # the naive form already fails at |u| = 20
    moderate = torch.tensor([-3.0, -0.5, 0.7, 3.0], dtype=torch.float64)
    direct = torch.log(BOUND * (1 - torch.tanh(moderate) ** 2))
    torch.testing.assert_close(tanh_log_jacobian(moderate, BOUND), direct, rtol=1e-9, atol=1e-9)


def _numerical_entropy(mean: float, std: float, bound: float, points: int = 200_001) -> float:
    """H(a) of a = b tanh(u), u ~ N(mean, std): -integral p(a) log p(a) da by quadrature over u."""
    u = torch.linspace(mean - 12 * std, mean + 12 * std, points, dtype=torch.float64)
    density_u = torch.exp(Normal(torch.tensor(mean, dtype=torch.float64), std).log_prob(u))
    log_density_a = Normal(torch.tensor(mean, dtype=torch.float64), std).log_prob(u) - tanh_log_jacobian(u, bound)
    return float(-(density_u * log_density_a).sum() * (u[1] - u[0]))


@pytest.mark.parametrize("mean,std", [(0.0, 0.3), (0.5, 1.0), (-1.0, 2.5)])
def test_entropy_estimate_is_unbiased_against_quadrature(mean, std):
    torch.manual_seed(1)
    n = 400_000
    dist = HybridDistribution(
        None, torch.full((n, 1), mean, dtype=torch.float64), torch.full((n, 1), std, dtype=torch.float64), bound=BOUND
    )
    samples = dist.continuous_entropy()
    standard_error = float(samples.std()) / math.sqrt(n)
    assert float(samples.mean()) == pytest.approx(_numerical_entropy(mean, std, BOUND), abs=4 * standard_error)


def test_squashed_entropy_has_a_maximum_so_the_bonus_cannot_grow_the_std_forever():
    entropies = {std: _numerical_entropy(0.0, std, BOUND) for std in (0.5, 1.0, 3.0, 10.0)}
    assert entropies[1.0] > entropies[0.5]
    assert entropies[10.0] < entropies[3.0] < entropies[1.0]  # a plain Gaussian's entropy grows as log std
    # and its gradient through the reparameterised sample points the same way: at std 10 the bonus shrinks std
    log_std = torch.tensor(math.log(10.0), dtype=torch.float64, requires_grad=True)
    torch.manual_seed(2)
    dist = HybridDistribution(
        None, torch.zeros(100_000, 1, dtype=torch.float64), log_std.exp().expand(100_000, 1), bound=BOUND
    )
    dist.continuous_entropy().mean().backward()
    assert log_std.grad < 0


def test_deterministic_action_is_the_squashed_mean_inside_the_bound():
    mean = torch.tensor([[-50.0, -0.3, 0.0, 0.3, 50.0]])
    choice, action = HybridDistribution(torch.tensor([[0.1, 2.0]]), mean, torch.ones_like(mean), bound=BOUND).mode()
    torch.testing.assert_close(action, BOUND * torch.tanh(mean))
    assert action.abs().max() <= BOUND and int(choice) == 1
    _, gaussian = HybridDistribution(None, mean, torch.ones_like(mean)).mode()
    torch.testing.assert_close(gaussian, mean)  # the plain head is unchanged


def test_env_action_of_a_sample_stays_inside_the_bound_and_kl_is_the_gaussians():
    torch.manual_seed(3)
    mean, std = 3 * torch.randn(1000, 3), torch.full((1000, 3), 4.0)
    dist = HybridDistribution(None, mean, std, bound=BOUND)
    _, u = dist.sample()
    assert dist.env_action(u).abs().max() <= BOUND
    plain = HybridDistribution(None, mean + 0.1, std * 1.1)
    squashed = HybridDistribution(None, mean + 0.1, std * 1.1, bound=BOUND)
    torch.testing.assert_close(squashed.kl_from(None, mean, std), plain.kl_from(None, mean, std))


def test_actor_with_a_bound_builds_the_squashed_head():
    actor = MultiHeadActor(4, 8, 2, 3, [16], std_mode="free", action_bound=BOUND)
    dist = actor(torch.randn(5, 4, 8))
    assert dist.bound == BOUND and dist.mode()[1].abs().max() <= BOUND
    assert MultiHeadActor(4, 8, 2, 3, [16], std_mode="free")(torch.randn(5, 4, 8)).bound is None
    with pytest.raises(ValueError, match="action_bound"):
        MultiHeadActor(4, 8, 2, 3, [16], action_bound=0.0)


def _host_rule(lr: float, kl: float, cfg: LearnerConfig) -> float:
    """rsl_rl's rule as it ran on the host before."""
    if kl > cfg.desired_kl * 2.0:
        return max(cfg.min_learning_rate, lr / 1.5)
    if 0.0 < kl < cfg.desired_kl / 2.0:
        return min(cfg.max_learning_rate, lr * 1.5)
    return lr


def test_device_learning_rate_rule_matches_the_host_rule():
    cfg = LearnerConfig(learning_rate=1e-3, desired_kl=0.01, min_learning_rate=1e-4, max_learning_rate=3e-3)
    kls = [
        0.05,
        0.05,
        0.0,
        0.001,
        0.001,
        0.001,
        0.001,
        0.001,
        0.001,
        0.01,
        0.02,
        0.0201,
        1.0,
        1.0,
        1.0,
        1.0,
        1.0,
        1.0,
        1.0,
        1.0,
        0.004,
    ]
    lr_host = cfg.learning_rate
    lr_device = torch.tensor(cfg.learning_rate, dtype=torch.float64)
    seen = set()
    for kl in kls:
        lr_host = _host_rule(lr_host, kl, cfg)
        adapt_learning_rate(lr_device, torch.tensor(kl), cfg)
        assert float(lr_device) == pytest.approx(lr_host, rel=1e-6)
        seen.add(round(lr_host, 12))
    assert cfg.min_learning_rate in seen and cfg.max_learning_rate in seen  # both clamps were reached


def test_tanh_head_starts_with_the_same_action_noise_near_zero():
    """init_noise_std is the env action's initial noise: u starts at init_noise_std / b, so b * tanh(u) ~ u * b."""
    actor = MultiHeadActor(4, 8, 2, 3, [16], std_mode="free", init_noise_std=1.0, action_bound=BOUND)
    torch.testing.assert_close(actor.log_std().exp(), torch.full((1, 3), 1.0 / BOUND))
    plain = MultiHeadActor(4, 8, 2, 3, [16], std_mode="free", init_noise_std=1.0)
    torch.testing.assert_close(plain.log_std().exp(), torch.ones(1, 3))
