"""Hybrid action distribution: a categorical choice and a diagonal Gaussian, per agent.

The two heads are conditionally independent given the observation, so the joint log-probability is
log pi(k, u | o) = log Cat(k | logits) + sum_j log N(u_j | mean_j, std_j), and the joint entropy is the
sum of the two heads' entropies. PPO's ratio is taken on the joint log-probability. With
`logits=None` the distribution is continuous only (the mappo and ppo baselines).

Written out by hand (rather than torch.distributions) so that sampling, log-prob, entropy and the
KL used by the adaptive learning rate are a handful of fused tensor ops over [..., A] batches with no
argument validation; tests check every formula against torch.distributions.
"""

from __future__ import annotations

import math

import torch

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


class HybridDistribution:
    """Batch of per-agent action distributions; leading dims are e.g. [N, A].

    logits: [..., K] unnormalised categorical logits, or None for a continuous-only distribution.
    mean, std: [..., C] (std broadcastable to mean).
    """

    def __init__(self, logits: torch.Tensor | None, mean: torch.Tensor, std: torch.Tensor):
        self.mean = mean
        self.std = std.expand_as(mean)
        self.log_std = torch.log(self.std)
        self.logits = logits
        # log-softmax once; every categorical quantity below is in terms of it
        self.choice_log_probs = None if logits is None else logits - torch.logsumexp(logits, dim=-1, keepdim=True)

    def sample(self) -> tuple[torch.Tensor | None, torch.Tensor]:
        """Draw (choice [...] int64 or None, continuous [..., C]) from the global torch RNG."""
        choice = None
        if self.choice_log_probs is not None:
            # Gumbel-max trick: argmax(log p + Gumbel noise) ~ Cat(p)
            uniform = torch.rand_like(self.choice_log_probs).clamp_(min=1e-12, max=1.0 - 1e-7)
            choice = torch.argmax(self.choice_log_probs - torch.log(-torch.log(uniform)), dim=-1)
        continuous = self.mean + self.std * torch.randn_like(self.mean)
        return choice, continuous

    def mode(self) -> tuple[torch.Tensor | None, torch.Tensor]:
        """Most likely (choice, continuous): argmax of the logits and the Gaussian mean."""
        choice = None if self.logits is None else torch.argmax(self.logits, dim=-1)
        return choice, self.mean

    def continuous_log_prob(self, continuous: torch.Tensor) -> torch.Tensor:
        z = (continuous - self.mean) / self.std
        return (-0.5 * z * z - self.log_std - _HALF_LOG_2PI).sum(dim=-1)

    def choice_log_prob(self, choice: torch.Tensor) -> torch.Tensor:
        return torch.gather(self.choice_log_probs, -1, choice.long().unsqueeze(-1)).squeeze(-1)

    def log_prob(self, choice: torch.Tensor | None, continuous: torch.Tensor) -> torch.Tensor:
        """Joint log-probability [...] of (choice, continuous)."""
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

    def continuous_entropy(self) -> torch.Tensor:
        """Entropy [...] of the diagonal Gaussian head."""
        return (self.log_std + 0.5 + _HALF_LOG_2PI).sum(dim=-1)

    def entropy(self) -> torch.Tensor:
        """Joint entropy [...] (the heads are independent given the observation)."""
        return self.choice_entropy() + self.continuous_entropy()

    def kl_from(self, old_logits: torch.Tensor | None, old_mean: torch.Tensor, old_std: torch.Tensor) -> torch.Tensor:
        """KL(old || self) [...], summed over both heads; old_* are a rollout's stored parameters."""
        old_std = old_std.expand_as(old_mean)
        kl = (
            self.log_std - torch.log(old_std)
            + (old_std.square() + (old_mean - self.mean).square()) / (2.0 * self.std.square())
            - 0.5
        ).sum(dim=-1)
        if self.choice_log_probs is not None and old_logits is not None:
            old_log_probs = old_logits - torch.logsumexp(old_logits, dim=-1, keepdim=True)
            kl = kl + (old_log_probs.exp() * (old_log_probs - self.choice_log_probs)).sum(dim=-1)
        return kl
