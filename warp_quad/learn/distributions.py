"""Hybrid action distribution: a categorical choice and a diagonal Gaussian, per agent.

The two heads are conditionally independent given the observation, so the joint log-probability is
log pi(k, u | o) = log Cat(k | logits) + log p(u | o), and the joint entropy is the sum of the two heads'
entropies. PPO's ratio is taken on the joint log-probability. With `logits=None` the distribution is
continuous only (the mappo and ppo baselines).

The continuous head is either a plain Gaussian (`bound=None`: the env receives u ~ N(mean, std) and clips it
far out) or a tanh-squashed Gaussian (`bound=b`: the env receives a = b * tanh(u), u ~ N(mean, std), as in SAC,
Brax and MuJoCo Playground). For the squashed head every quantity is that of `a`, what the env receives:

    log p(a) = log N(u | mean, std) - sum_j log(b * (1 - tanh(u_j)^2))
    H(a)     = H(N(mean, std)) + E_u[sum_j log(b * (1 - tanh(u_j)^2))]      (one reparameterised sample)

so an entropy bonus cannot buy entropy by pushing mass past the action range: beyond it the Jacobian
shrinks the density's spread again and H(a) has a maximum at a finite std. The rollout stores u (the
pre-squash sample), so log-probabilities never go through atanh of a saturated action; tanh is a bijection,
so KL(old || new) of the squashed heads equals that of their Gaussians.

Written out by hand (rather than torch.distributions) so that sampling, log-prob, entropy and the KL used by
the adaptive learning rate are a handful of fused tensor ops over [..., A] batches with no argument
validation; tests check every formula against torch.distributions and numerical references.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_LOG_2 = math.log(2.0)


def tanh_log_jacobian(u: torch.Tensor, bound: float) -> torch.Tensor:
    """log |d(b tanh u)/du| = log b + log(1 - tanh(u)^2), elementwise, stable for large |u|."""
    # 1 - tanh(u)^2 = 4 / (e^u + e^-u)^2  ->  log = 2 (log 2 - u - softplus(-2u))
    return math.log(bound) + 2.0 * (_LOG_2 - u - F.softplus(-2.0 * u))


class HybridDistribution:
    """Batch of per-agent action distributions; leading dims are e.g. [N, A].

    logits: [..., K] unnormalised categorical logits, or None for a continuous-only distribution.
    mean, std: [..., C] (std broadcastable to mean) of the Gaussian over u.
    bound: None for a plain Gaussian head, else the squashed head's action bound b (a = b tanh u).
    """

    def __init__(self, logits: torch.Tensor | None, mean: torch.Tensor, std: torch.Tensor, bound: float | None = None):
        if bound is not None and not bound > 0:
            raise ValueError(f"the squashed head's bound must be positive, got {bound!r}")
        self.mean = mean
        self.std = std.expand_as(mean)
        self.log_std = torch.log(self.std)
        self.logits = logits
        self.bound = bound
        # log-softmax once; every categorical quantity below is in terms of it
        self.choice_log_probs = None if logits is None else logits - torch.logsumexp(logits, dim=-1, keepdim=True)

    @property
    def squashed(self) -> bool:
        return self.bound is not None

    def env_action(self, u: torch.Tensor) -> torch.Tensor:
        """What the env receives for a continuous sample u: u itself, or b * tanh(u)."""
        return u if self.bound is None else self.bound * torch.tanh(u)

    def sample(self) -> tuple[torch.Tensor | None, torch.Tensor]:
        """Draw (choice [...] int64 or None, u [..., C]) from the global torch RNG; u is pre-squash."""
        choice = None if self.choice_log_probs is None else self.sample_choice()
        return choice, self.sample_continuous()

    def sample_choice(self, generator: torch.Generator | None = None) -> torch.Tensor:
        """A categorical draw [...] int64 (Gumbel-max: argmax(log p + Gumbel noise) ~ Cat(p))."""
        log_probs = self.choice_log_probs
        if generator is None:  # rand_like follows the tensor's strides: training's stream stays what it was
            uniform = torch.rand_like(log_probs)
        else:
            uniform = torch.rand(log_probs.shape, generator=generator, device=log_probs.device, dtype=log_probs.dtype)
        uniform = uniform.clamp_(min=1e-12, max=1.0 - 1e-7)
        return torch.argmax(log_probs - torch.log(-torch.log(uniform)), dim=-1)

    def sample_continuous(self, generator: torch.Generator | None = None) -> torch.Tensor:
        """A Gaussian draw u [..., C] (pre-squash)."""
        if generator is None:
            noise = torch.randn_like(self.mean)
        else:
            noise = torch.randn(self.mean.shape, generator=generator, device=self.mean.device, dtype=self.mean.dtype)
        return self.mean + self.std * noise

    def mode(self) -> tuple[torch.Tensor | None, torch.Tensor]:
        """The deterministic action (choice, env action): argmax of the logits and the (squashed) Gaussian mean."""
        choice = None if self.logits is None else torch.argmax(self.logits, dim=-1)
        return choice, self.env_action(self.mean)

    def continuous_log_prob(self, u: torch.Tensor) -> torch.Tensor:
        """log-density [...] of the env action that the pre-squash sample u gives."""
        z = (u - self.mean) / self.std
        log_prob = -0.5 * z * z - self.log_std - _HALF_LOG_2PI
        if self.bound is not None:
            log_prob = log_prob - tanh_log_jacobian(u, self.bound)
        return log_prob.sum(dim=-1)

    def choice_log_prob(self, choice: torch.Tensor) -> torch.Tensor:
        return torch.gather(self.choice_log_probs, -1, choice.long().unsqueeze(-1)).squeeze(-1)

    def log_prob(self, choice: torch.Tensor | None, continuous: torch.Tensor) -> torch.Tensor:
        """Joint log-probability [...] of (choice, continuous), continuous being the pre-squash sample u."""
        log_prob = self.continuous_log_prob(continuous)
        if self.choice_log_probs is not None:
            if choice is None:
                raise ValueError("this distribution has a choice head: log_prob needs the sampled choice")
            log_prob = log_prob + self.choice_log_prob(choice)
        return log_prob

    def choice_entropy(self) -> torch.Tensor:
        """Entropy [...] of the categorical head (zeros when there is none)."""
        if self.choice_log_probs is None:
            return torch.zeros_like(self.mean[..., 0])
        return -(self.choice_log_probs.exp() * self.choice_log_probs).sum(dim=-1)

    def gaussian_entropy(self) -> torch.Tensor:
        """Entropy [...] of the Gaussian over u (closed form)."""
        return (self.log_std + 0.5 + _HALF_LOG_2PI).sum(dim=-1)

    def continuous_entropy(self) -> torch.Tensor:
        """Entropy [...] of the env action: the Gaussian's, plus for the squashed head a one-sample estimate of
        E[log-Jacobian] (reparameterised, so its gradient reaches mean and std; uses the global torch RNG)."""
        entropy = self.gaussian_entropy()
        if self.bound is not None:
            u = self.mean + self.std * torch.randn_like(self.mean)
            entropy = entropy + tanh_log_jacobian(u, self.bound).sum(dim=-1)
        return entropy

    def entropy(self) -> torch.Tensor:
        """Joint entropy [...] (the heads are independent given the observation)."""
        return self.choice_entropy() + self.continuous_entropy()

    def kl_from(self, old_logits: torch.Tensor | None, old_mean: torch.Tensor, old_std: torch.Tensor) -> torch.Tensor:
        """KL(old || self) [...], summed over both heads; old_* are a rollout's stored parameters.

        The squash is the same bijection for old and new, so the Gaussians' KL is the squashed heads' KL."""
        old_std = old_std.expand_as(old_mean)
        kl = (
            self.log_std
            - torch.log(old_std)
            + (old_std.square() + (old_mean - self.mean).square()) / (2.0 * self.std.square())
            - 0.5
        ).sum(dim=-1)
        if self.choice_log_probs is not None and old_logits is not None:
            old_log_probs = old_logits - torch.logsumexp(old_logits, dim=-1, keepdim=True)
            kl = kl + (old_log_probs.exp() * (old_log_probs - self.choice_log_probs)).sum(dim=-1)
        return kl
