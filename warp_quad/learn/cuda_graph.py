"""A step that runs eagerly a few times, is then captured as a CUDA graph once and replayed from then on.

The graphed policy step (graphed_act.py) and the graphed PPO mini-batch step (graphed_update.py) share it. The
first WARMUP calls run the step eagerly on a side stream (real steps; they create lazily made state such as
Adam's and warm cuBLAS, as torch's whole-network capture recipe does), the next one captures it there and
replays it, and every later call only replays. A replay's outputs are the captured tensors, which the next
replay overwrites.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

WARMUP = 3  # eager steps before the capture


class WarmedUpGraph:
    def __init__(self, device: torch.device):
        self.device = device
        self.stream = torch.cuda.Stream(device=device)
        self.graph: torch.cuda.CUDAGraph | None = None
        self.outputs = None
        self.eager_steps = 0

    def run(self, body: Callable, before: Callable[[], None] | None = None):
        """One step: `body()` eagerly, captured or replayed; `before()` runs on the side stream ahead of an
        eager or captured body (for example unsetting gradients, so that backward in the graph writes them)."""
        if self.graph is not None:
            self.graph.replay()
            return self.outputs
        main = torch.cuda.current_stream(self.device)
        self.stream.wait_stream(main)
        with torch.cuda.stream(self.stream):
            if before is not None:
                before()
            if self.eager_steps < WARMUP:
                outputs = body()
                self.eager_steps += 1
            else:  # capture (records, runs nothing), then replay this step
                self.graph = torch.cuda.CUDAGraph()
                with torch.cuda.graph(self.graph, stream=self.stream):
                    self.outputs = body()
                outputs = None
        main.wait_stream(self.stream)
        if outputs is None:
            self.graph.replay()
            return self.outputs
        values = outputs.values() if isinstance(outputs, dict) else outputs
        for value in values:  # made on the side stream, read on the main one: keep them until then
            if value is not None:
                value.record_stream(main)
        return outputs
