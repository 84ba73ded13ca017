"""One PPO mini-batch step (gather, losses, backward, the KL rule, gradient clipping, Adam) as a CUDA graph.

On a large GPU the eager step is launch-bound: a few hundred small kernels from Python, about 10 ms a mini-batch
at 4,096 and at 8,192 worlds alike on an H100 (docs/PERFORMANCE.md), so the update took 29-42 % of an iteration.
Replaying a captured graph issues them in one call. The step must then be static: the mini-batch is gathered
inside the graph from the rollout storage (whose tensors never move) through an index buffer that each replay
refills, the gradients and Adam's state (`capturable=True`) live at fixed addresses, and the learning rate is the
0-d device tensor that the KL rule already updates in place. Warm-up, capture and replay: cuda_graph.py.
`learner.graph_update=true` turns it on; the CPU, several ranks and the eager path are unchanged.
"""

from __future__ import annotations

import torch

from warp_quad.learn.cuda_graph import WarmedUpGraph


class GraphedMiniBatchStep:
    """Replays one captured mini-batch step of `learner` (a MAPPO on CUDA) over `flat` (the storage's flattened
    tensors, fixed for the learner's life) for each index tensor of `mini_batch_size` env-steps."""

    def __init__(self, learner, flat: dict[str, torch.Tensor], mini_batch_size: int):
        self.learner = learner
        self.flat = flat
        self.index = torch.zeros(mini_batch_size, dtype=torch.long, device=learner.device)
        self.steps = WarmedUpGraph(learner.device)

    @property
    def graph(self) -> torch.cuda.CUDAGraph | None:
        return self.steps.graph

    def _body(self) -> dict[str, torch.Tensor]:
        batch = {name: tensor[self.index] for name, tensor in self.flat.items()}
        return {name: value.detach() for name, value in self.learner.gradient_step(batch).items()}

    def _unset_gradients(self) -> None:
        # unset gradients: inside the graph, backward then writes them instead of adding
        self.learner.optimizer.zero_grad(set_to_none=True)

    def step(self, index: torch.Tensor) -> dict[str, torch.Tensor]:
        """One mini-batch step on the env-steps `index`; returns its losses (detached; overwritten by the next)."""
        self.index.copy_(index)
        return self.steps.run(self._body, before=self._unset_gradients)
