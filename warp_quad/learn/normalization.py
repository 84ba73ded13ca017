"""Running normalisers: observations (exact running mean/std) and value targets (MAPPO's ValueNorm).

Both are nn.Modules whose statistics are buffers, so they travel in the policy's state_dict and
checkpoints, live on the learner's device, and are updated in place (safe inside torch.inference_mode).
With `ranks` set (data-parallel training, learn/distributed.py) every update uses the samples of every rank,
so all ranks keep the same statistics.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import nn

if TYPE_CHECKING:
    from warp_quad.learn.distributed import RankGroup


class RunningMeanStd(nn.Module):
    """Running mean and variance of features of shape `shape` over every sample seen so far.

    update() merges a batch's moments with the running ones (Chan et al.'s parallel algorithm), so the
    result equals the mean/variance of all samples concatenated, whatever the batch split. Statistics
    are kept in float64 (they are tiny vectors); normalize() uses float32 copies.
    """

    def __init__(self, shape: int | tuple[int, ...], eps: float = 1e-8, clip: float | None = 10.0):
        super().__init__()
        self.shape = (shape,) if isinstance(shape, int) else tuple(shape)
        self.eps = eps
        self.clip = clip
        self.register_buffer("mean", torch.zeros(self.shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(self.shape, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("mean_f32", torch.zeros(self.shape))
        self.register_buffer("inv_std_f32", torch.ones(self.shape))
        self.ranks: RankGroup | None = None  # None: this process's samples only

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """x: [..., *shape]; every leading index is one sample."""
        if x.shape[x.dim() - len(self.shape) :] != self.shape:
            raise ValueError(
                f"RunningMeanStd expects samples of shape {self.shape}, got a batch of shape {tuple(x.shape)}"
            )
        samples = x.reshape(-1, *self.shape)
        if samples.shape[0] == 0:
            return
        if self.ranks is None:
            batch_count = samples.shape[0]
            batch_var, batch_mean = torch.var_mean(samples, dim=0, unbiased=False)
            batch_mean = batch_mean.double()
            batch_var = batch_var.double()
        else:  # moments of every rank's samples (every rank holds as many), one all-reduce
            batch_count = samples.shape[0] * self.ranks.world_size
            samples = samples.double()
            batch_mean, batch_square_mean = self.ranks.mean_(
                torch.stack([samples.mean(dim=0), samples.square().mean(dim=0)])
            )
            batch_var = (batch_square_mean - batch_mean.square()).clamp(min=0.0)
        total = self.count + batch_count
        delta = batch_mean - self.mean
        new_mean = self.mean + delta * (batch_count / total)
        m2 = self.var * self.count + batch_var * batch_count + delta.square() * (self.count * batch_count / total)
        self.mean.copy_(new_mean)
        self.var.copy_(m2 / total)
        self.count.copy_(total)
        self.mean_f32.copy_(self.mean)
        self.inv_std_f32.copy_(torch.rsqrt(self.var + self.eps))

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        y = (x - self.mean_f32) * self.inv_std_f32
        return y if self.clip is None else y.clamp(-self.clip, self.clip)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.normalize(x)


class ValueNormalizer(nn.Module):
    """MAPPO's value normaliser: debiased exponential moving mean/variance of the return targets.

    The critic predicts normalised values; GAE works on denormalize(prediction) and the value loss on
    normalize(returns). beta close to 1 gives long memory; debiasing (dividing by 1 - beta^k) removes
    the zero-initialisation bias of the first updates. var is floored at `min_var` as in MAPPO.
    """

    def __init__(self, shape: int | tuple[int, ...] = (), beta: float = 0.99, min_var: float = 1e-2):
        super().__init__()
        self.shape = (shape,) if isinstance(shape, int) else tuple(shape)
        self.beta = beta
        self.min_var = min_var
        self.register_buffer("running_mean", torch.zeros(self.shape, dtype=torch.float64))
        self.register_buffer("running_mean_sq", torch.zeros(self.shape, dtype=torch.float64))
        self.register_buffer("debiasing_term", torch.zeros((), dtype=torch.float64))
        self.ranks: RankGroup | None = None  # None: this process's returns only

    def mean_var(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Current (mean, var); (0, 1), i.e. the identity, before the first update (no host sync)."""
        updated = self.debiasing_term > 0.0
        debias = self.debiasing_term.clamp(min=1e-12)
        mean = torch.where(updated, self.running_mean / debias, 0.0)
        var = torch.where(updated, (self.running_mean_sq / debias - mean.square()).clamp(min=self.min_var), 1.0)
        return mean.float(), var.float()

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """x: [..., *shape] of return targets."""
        samples = x.reshape(-1, *self.shape).double()
        if self.ranks is None:
            batch_mean = samples.mean(dim=0)
            batch_sq_mean = samples.square().mean(dim=0)
        else:  # every rank's returns, one all-reduce
            batch_mean, batch_sq_mean = self.ranks.mean_(
                torch.stack([samples.mean(dim=0), samples.square().mean(dim=0)])
            )
        self.running_mean.mul_(self.beta).add_(batch_mean * (1.0 - self.beta))
        self.running_mean_sq.mul_(self.beta).add_(batch_sq_mean * (1.0 - self.beta))
        self.debiasing_term.mul_(self.beta).add_(1.0 - self.beta)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        mean, var = self.mean_var()
        return (x - mean) * torch.rsqrt(var)

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        mean, var = self.mean_var()
        return x * torch.sqrt(var) + mean
