"""How one robot's K rolled-out candidates become its new nominal knot sequence.

`mppi`: softmax of the returns, normalised by their spread across the robot's candidates so that one temperature
fits every task and reward scale (as DIAL-MPC does); `best`: the candidate with the highest return (MuJoCo MPC's
predictive sampling). Both are batched over robots and stay on the device (no host sync).
"""

from __future__ import annotations

import torch

SPREAD_FLOOR = 1e-6  # returns that all agree give uniform weights instead of dividing by zero


def candidate_weights(returns: torch.Tensor, update: str, temperature: float) -> torch.Tensor:
    """returns [E, K] -> weights [E, K], each row summing to 1."""
    if update == "best":
        best = returns.argmax(dim=1, keepdim=True)
        return torch.zeros_like(returns).scatter_(1, best, 1.0)
    if update == "mppi":
        spread = returns.std(dim=1, keepdim=True, correction=0).clamp_min(SPREAD_FLOOR)
        score = (returns - returns.amax(dim=1, keepdim=True)) / (temperature * spread)
        return torch.softmax(score, dim=1)
    raise ValueError(f"unknown update {update!r}; allowed: mppi, best")


def combine_candidates(weights: torch.Tensor, candidates: torch.Tensor) -> torch.Tensor:
    """weights [E, K], candidates [E, K, knots, D] -> new nominal [E, knots, D]."""
    return torch.einsum("ek,ekjd->ejd", weights, candidates)
