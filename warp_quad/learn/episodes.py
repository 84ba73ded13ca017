"""Episode statistics kept on the device: per-world counters and a window of the last K finished episodes.

Like rsl_rl's 100-episode buffers, but as tensors: finished episodes are scattered into a ring buffer
with a cumulative-sum rank (no boolean indexing, so no host sync per step). `summary()` is the one host
read per iteration. With several ranks its window means are over every rank's last `window` episodes.
"""

from __future__ import annotations

import math

import torch

from warp_quad.learn.distributed import RankGroup


class EpisodeTracker:
    def __init__(self, num_envs: int, window: int, device: torch.device | str, ranks: RankGroup | None = None):
        self.num_envs = num_envs
        self.window = window
        self.ranks = ranks  # with several ranks the summary covers every rank's window and iteration counts
        device = torch.device(device)
        self.length = torch.zeros(num_envs, dtype=torch.long, device=device)  # steps of the running episode
        self.team_return = torch.zeros(num_envs, dtype=torch.float32, device=device)
        # ring of the last `window` episodes; slot `window` is a sink for worlds that did not finish
        self.ring_length = torch.zeros(window + 1, dtype=torch.float64, device=device)
        self.ring_return = torch.zeros(window + 1, dtype=torch.float64, device=device)
        self.ring_success = torch.zeros(window + 1, dtype=torch.float64, device=device)
        self.ring_next = torch.zeros((), dtype=torch.long, device=device)
        self.total_finished = torch.zeros((), dtype=torch.long, device=device)
        # per-iteration sums (reset by summary())
        self.iteration_finished = torch.zeros((), dtype=torch.float64, device=device)
        self.iteration_terminated = torch.zeros((), dtype=torch.float64, device=device)
        self.iteration_steps = 0

    def record_step(self, team_reward: torch.Tensor, terminated: torch.Tensor, truncated: torch.Tensor) -> None:
        """team_reward [N] (sum over agents), terminated / truncated [N] bool."""
        done = terminated | truncated
        self.length += 1
        self.team_return += team_reward
        rank = torch.cumsum(done.long(), dim=0) - 1  # position of each finished world among this step's
        slot = torch.where(done, (self.ring_next + rank) % self.window, self.window)
        self.ring_length.scatter_(0, slot, self.length.double())
        self.ring_return.scatter_(0, slot, self.team_return.double())
        self.ring_success.scatter_(0, slot, (truncated & ~terminated).double())
        finished = done.sum()
        self.ring_next.copy_((self.ring_next + finished) % self.window)
        self.total_finished += finished
        self.iteration_finished += finished
        self.iteration_terminated += terminated.sum()
        self.iteration_steps += self.num_envs
        self.length.masked_fill_(done, 0)
        self.team_return.masked_fill_(done, 0.0)

    def summary(self) -> dict[str, float]:
        """Window means (nan before the first finished episode) and this iteration's counts; resets the latter."""
        count = self.total_finished.clamp(max=self.window).double()
        sums = torch.stack(
            [
                self.ring_length[: self.window].sum(),
                self.ring_return[: self.window].sum(),
                self.ring_success[: self.window].sum(),
                count,
                self.iteration_finished,
                self.iteration_terminated,
            ]
        )
        steps = self.iteration_steps
        if self.ranks is not None:
            self.ranks.sum_(sums)
            steps *= self.ranks.world_size  # every rank steps the same number of worlds
        length_sum, return_sum, success_sum, count, finished, terminated = sums.tolist()
        steps = max(steps, 1)
        self.iteration_finished.zero_()
        self.iteration_terminated.zero_()
        self.iteration_steps = 0
        nan = math.nan
        return {
            "episodes_finished": finished,
            "termination_rate": terminated / steps,
            "mean_episode_length": length_sum / count if count > 0 else nan,
            "mean_episode_return": return_sum / count if count > 0 else nan,
            "success_fraction": success_sum / count if count > 0 else nan,
        }

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {
            name: getattr(self, name).clone()
            for name in (
                "length",
                "team_return",
                "ring_length",
                "ring_return",
                "ring_success",
                "ring_next",
                "total_finished",
            )
        }

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        for name, value in state.items():
            getattr(self, name).copy_(value)

    def restart_episodes(self) -> None:
        """Forget the running episodes (the env was reset); finished-episode statistics stay."""
        self.length.zero_()
        self.team_return.zero_()
