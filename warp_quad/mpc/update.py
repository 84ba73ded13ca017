"""How one robot's K rolled-out candidates become its new nominal knot sequence.

`mppi`: softmax of the returns, normalised by their spread across the robot's candidates so that one temperature
fits every task and reward scale (as DIAL-MPC does); `best`: the candidate with the highest return (MuJoCo MPC's
predictive sampling); `rank`: weights by rank alone, CMA-ES's log-rank recombination over the better half
(Hansen, "The CMA Evolution Strategy: A Tutorial", 2016), so that an outlying return (a fall cost hundreds of
times the tracking reward) cannot flatten the weights of the candidates that differ by tracking. All are batched
over robots and stay on the device (no host sync).
"""

from __future__ import annotations

import math

import torch

SPREAD_FLOOR = 1e-6  # returns that all agree give uniform weights instead of dividing by zero


def candidate_weights(returns: torch.Tensor, update: str, temperature: float) -> torch.Tensor:
    """returns [E, K] -> weights [E, K], each row summing to 1."""
    if update == "best":
        best = returns.argmax(dim=1, keepdim=True)
        return torch.zeros_like(returns).scatter_(1, best, 1.0)
    if update == "rank":
        return rank_weights(returns.shape[1], returns)[returns.argsort(dim=1, descending=True).argsort(dim=1)]
    if update == "mppi":
        spread = returns.std(dim=1, keepdim=True, correction=0).clamp_min(SPREAD_FLOOR)
        score = (returns - returns.amax(dim=1, keepdim=True)) / (temperature * spread)
        return torch.softmax(score, dim=1)
    raise ValueError(f"unknown update {update!r}; allowed: mppi, best, rank")


def rank_weights(samples: int, like: torch.Tensor) -> torch.Tensor:
    """[K] weight of the candidate ranked r (0: the best): log(mu + 1/2) - log(r + 1) for the best mu = ceil(K / 2),
    0 below them, summing to 1."""
    mu = (samples + 1) // 2
    ranks = torch.arange(samples, dtype=like.dtype, device=like.device)
    weights = (math.log(mu + 0.5) - torch.log1p(ranks)).clamp_min(0.0)
    weights = torch.where(ranks < mu, weights, torch.zeros_like(weights))
    return weights / weights.sum()


def combine_candidates(weights: torch.Tensor, candidates: torch.Tensor) -> torch.Tensor:
    """weights [E, K], candidates [E, K, knots, D] -> new nominal [E, knots, D]."""
    return torch.einsum("ek,ekjd->ejd", weights, candidates)
