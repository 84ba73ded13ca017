"""The rollout's policy step (normalisers, actor, critic, sampling, the storage's writes) as a CUDA graph.

Per control step the policy is some seventy small kernels launched from Python for a few GFLOP of matmuls:
0.6-0.7 ms of the device's timeline at 4,096 worlds on an H100 or H200 (`bench train`, docs/PERFORMANCE.md),
a fifth of the learner's share of an iteration. Replaying a captured graph issues them in one call. The step
must then be static: the observation and state are copied into fixed buffers, the storage row is a device
index (`slot`) that each replay's fill sets to the storage's step, and the noise comes from torch's graph-safe
Philox state, which every replay advances, so each step draws fresh noise. Warm-up, capture and replay:
cuda_graph.py. Its outputs are fixed tensors that the next step overwrites; the env reads them before then.
"""

from __future__ import annotations

import torch

from warp_quad.learn.cuda_graph import WarmedUpGraph


class GraphedPolicyStep:
    """Replays one captured `learner.policy_step` (a MAPPO on CUDA) for observations and states of one shape."""

    def __init__(self, learner, actor_obs: torch.Tensor, state: torch.Tensor):
        self.learner = learner
        self.actor_obs = torch.zeros_like(actor_obs)
        self.state = torch.zeros_like(state)
        self.slot = torch.zeros(1, dtype=torch.long, device=learner.device)
        self.steps = WarmedUpGraph(learner.device)

    @property
    def graph(self) -> torch.cuda.CUDAGraph | None:
        return self.steps.graph

    def fits(self, actor_obs: torch.Tensor, state: torch.Tensor) -> bool:
        """Whether this graph's input buffers take these tensors."""
        return all(
            new.shape == old.shape and new.dtype == old.dtype
            for new, old in ((actor_obs, self.actor_obs), (state, self.state))
        )

    def _body(self) -> tuple[torch.Tensor | None, torch.Tensor]:
        return self.learner.policy_step(self.actor_obs, self.state, slot=self.slot)

    def step(self, actor_obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor]:
        """One policy step on these inputs into the storage's current row; returns (choice, env action)."""
        self.actor_obs.copy_(actor_obs)
        self.state.copy_(state)
        self.slot.fill_(self.learner.storage.step)
        return self.steps.run(self._body)
