"""Action sequences as linear splines over a few knots: the matrices that evaluate and time-shift them.

A sequence of H control steps is set by `knots` values at evenly spaced knot times; the actions in between are
linear interpolations. Both operations the planner needs are linear in the knot values, so they are matrices made
once: `basis` [H, knots] turns knots into the H actions, `shift` [knots, knots] moves the sequence R steps on
(warm start; past the end the last knot's value is held).
"""

from __future__ import annotations

import torch


def knot_times(horizon: int, knots: int) -> torch.Tensor:
    """Control-step time of each knot: 0 ... H-1 evenly (one knot: 0)."""
    if knots == 1:
        return torch.zeros(1, dtype=torch.float64)
    return torch.linspace(0.0, horizon - 1, knots, dtype=torch.float64)


def interpolation_weights(times: torch.Tensor, knot_time: torch.Tensor) -> torch.Tensor:
    """[len(times), knots]: weights of each knot in the linear spline at `times` (clamped to the knot span)."""
    knots = knot_time.numel()
    weights = torch.zeros(times.numel(), knots, dtype=torch.float64)
    if knots == 1:
        weights[:, 0] = 1.0
        return weights
    t = times.clamp(float(knot_time[0]), float(knot_time[-1]))
    right = torch.searchsorted(knot_time, t, right=True).clamp(1, knots - 1)
    left = right - 1
    span = knot_time[right] - knot_time[left]
    frac = (t - knot_time[left]) / span
    rows = torch.arange(times.numel())
    weights[rows, left] += 1.0 - frac
    weights[rows, right] += frac
    return weights


def spline_basis(horizon: int, knots: int) -> torch.Tensor:
    """[H, knots]: actions = basis @ knot values."""
    return interpolation_weights(torch.arange(horizon, dtype=torch.float64), knot_times(horizon, knots))


def spline_shift(horizon: int, knots: int, steps: int) -> torch.Tensor:
    """[knots, knots]: knot values of the sequence `steps` control steps later (the last value held past the end)."""
    times = knot_times(horizon, knots)
    return interpolation_weights(times + steps, times)
