"""Where a training rollout's time goes, phase by phase, as the device sees it (`bench train` only).

The control step is left as training runs it (the env's captured graph, eager torch around it); each phase's
calls are bracketed by CUDA events on torch's stream, which the env's Warp stream joins before and after its
graph, so an interval is the device's timeline from the phase's first launch to its last kernel, including any
time the device waited for the host to launch it. On the CPU every op is synchronous, so the host clock is the
same measure. Phases: `policy` (normalisers, actor and critic, sampling, the storage of the policy step), `env`
(env.step: actions, RMPs, physics, rewards, observations, resets), `bookkeeping` (the env step's storage and
bootstrap values, episode statistics); what is left of the rollout (the method's views of observations and
actions, the returns) is `other`.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import torch

PHASES = ("policy", "env", "bookkeeping")


class RolloutPhases:
    """Wraps a Runner's per-step calls to time them; `seconds()` sums the intervals since the last `reset()`."""

    def __init__(self, runner) -> None:
        self.cuda = runner.device.type == "cuda"
        self._intervals: dict[str, list] = {phase: [] for phase in PHASES}
        runner.alg.act = self._timed("policy", runner.alg.act)
        runner.env.step = self._timed("env", runner.env.step)
        runner.alg.process_env_step = self._timed("bookkeeping", runner.alg.process_env_step)
        runner._track_step = self._timed("bookkeeping", runner._track_step)

    def _timed(self, phase: str, call: Callable) -> Callable:
        intervals = self._intervals[phase]

        def timed(*args, **kwargs):
            start = self._mark()
            result = call(*args, **kwargs)
            intervals.append((start, self._mark()))
            return result

        return timed

    def _mark(self):
        if not self.cuda:
            return time.perf_counter()
        event = torch.cuda.Event(enable_timing=True)
        event.record()
        return event

    def reset(self) -> None:
        for intervals in self._intervals.values():
            intervals.clear()

    def seconds(self) -> dict[str, float]:
        """Seconds per phase over the intervals recorded since reset() (synchronises the device once)."""
        if self.cuda:
            torch.cuda.synchronize()
            return {
                phase: sum(start.elapsed_time(end) for start, end in intervals) / 1000.0
                for phase, intervals in self._intervals.items()
            }
        return {phase: sum(end - start for start, end in intervals) for phase, intervals in self._intervals.items()}
