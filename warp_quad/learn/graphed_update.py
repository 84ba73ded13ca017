"""One PPO mini-batch step (gather, losses, backward, the KL rule, gradient clipping, Adam) as a CUDA graph.

On a large GPU the eager step is launch-bound: a few hundred small kernels from Python, about 10 ms a mini-batch
at 4,096 and at 8,192 worlds alike on an H100 (docs/PERFORMANCE.md), so the update took 29-42 % of an iteration.
Replaying a captured graph issues them in one call. The step must then be static: the mini-batch is gathered
inside the graph from the rollout storage (whose tensors never move) through an index buffer that each replay
refills, the gradients and Adam's state (`capturable=True`) live at fixed addresses, and the learning rate is the
0-d device tensor that the KL rule already updates in place. The first WARMUP steps run eagerly on a side
stream (real steps, as the eager learner would take them; they create Adam's state and warm cuBLAS), then the
next step is captured and every later one replays. `learner.graph_update=true` turns it on; the CPU, several
ranks and the eager path are unchanged.
"""

from __future__ import annotations

import torch

WARMUP = 3  # eager steps before the capture (torch's whole-network capture recipe uses a few)


class GraphedMiniBatchStep:
    """Replays one captured mini-batch step of `learner` (a MAPPO on CUDA) over `flat` (the storage's flattened
    tensors, fixed for the learner's life) for each index tensor of `mini_batch_size` env-steps."""

    def __init__(self, learner, flat: dict[str, torch.Tensor], mini_batch_size: int):
        self.learner = learner
        self.flat = flat
        self.index = torch.zeros(mini_batch_size, dtype=torch.long, device=learner.device)
        self.stream = torch.cuda.Stream(device=learner.device)
        self.graph: torch.cuda.CUDAGraph | None = None
        self.outputs: dict[str, torch.Tensor] | None = None
        self.eager_steps = 0

    def _body(self) -> dict[str, torch.Tensor]:
        batch = {name: tensor[self.index] for name, tensor in self.flat.items()}
        return {name: value.detach() for name, value in self.learner.gradient_step(batch).items()}

    def step(self, index: torch.Tensor) -> dict[str, torch.Tensor]:
        """One mini-batch step on the env-steps `index`; returns its losses (detached; overwritten by the next)."""
        self.index.copy_(index)
        if self.graph is not None:
            self.graph.replay()
            return self.outputs
        self.stream.wait_stream(torch.cuda.current_stream(self.learner.device))
        with torch.cuda.stream(self.stream):
            # unset gradients: inside the graph, backward then writes them instead of adding
            self.learner.optimizer.zero_grad(set_to_none=True)
            if self.eager_steps < WARMUP:
                outputs = self._body()
                self.eager_steps += 1
            else:  # capture (records, runs nothing), then replay this step
                self.graph = torch.cuda.CUDAGraph()
                with torch.cuda.graph(self.graph, stream=self.stream):
                    self.outputs = self._body()
                outputs = None
        main = torch.cuda.current_stream(self.learner.device)
        main.wait_stream(self.stream)
        if outputs is None:
            self.graph.replay()
            return self.outputs
        for value in outputs.values():  # made on the side stream, read on the main one: keep them until then
            value.record_stream(main)
        return outputs
