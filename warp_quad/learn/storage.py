"""Rollout storage on the environment's device, GAE with terminations vs truncations, mini-batches.

Layout: time-major [T, N, A, ...] (T steps, N worlds, A learner agents). Every write is an in-place
copy into a preallocated buffer (`buffer[step].copy_(x)`): the environment hands out views of its own
buffers, which it overwrites on the next step, so the storage never keeps a reference to them.

Bootstrapping. A step that ends an episode is either *terminated* (the robot fell: the value of what
follows is 0) or *truncated* (time limit: the episode would have continued, so the target bootstraps
with V(terminal_state), the critic's value of the state just before the auto-reset). In both cases the
advantage recursion stops at that step, because the next stored step belongs to a new episode:

    next_value_t = bootstrap_value_t                        if done_t  (0 if terminated, V(s_T) if truncated)
                   values_{t+1}  (last_values at t = T-1)    otherwise
    delta_t      = r_t + gamma * next_value_t - values_t
    A_t          = delta_t + gamma * lam * (1 - done_t) * A_{t+1}
    returns_t    = A_t + values_t
"""

from __future__ import annotations

from collections.abc import Iterator

import torch


class RolloutStorage:
    def __init__(
        self,
        num_steps: int,
        num_envs: int,
        num_agents: int,
        actor_input_dim: int,
        state_dim: int,
        num_choices: int,
        action_dim: int,
        device: torch.device | str,
    ):
        T, N, A = num_steps, num_envs, num_agents
        self.num_steps, self.num_envs, self.num_agents = T, N, A
        self.num_choices = num_choices
        self.device = torch.device(device)
        f32 = dict(device=self.device, dtype=torch.float32)
        # policy inputs as the actor / critic saw them (normalised, agent id appended)
        self.actor_inputs = torch.zeros(T, N, A, actor_input_dim, **f32)
        self.critic_inputs = torch.zeros(T, N, state_dim, **f32)
        # actions and the distribution that drew them (for the ratio and the KL)
        self.choices = torch.zeros(T, N, A, dtype=torch.long, device=self.device) if num_choices > 0 else None
        self.actions = torch.zeros(T, N, A, action_dim, **f32)
        self.choice_logits = torch.zeros(T, N, A, num_choices, **f32) if num_choices > 0 else None
        self.action_mean = torch.zeros(T, N, A, action_dim, **f32)
        self.action_std = torch.zeros(T, N, A, action_dim, **f32)
        self.log_probs = torch.zeros(T, N, A, **f32)
        self.values = torch.zeros(T, N, A, **f32)  # denormalised V(s_t)
        # environment feedback
        self.rewards = torch.zeros(T, N, A, **f32)
        self.terminated = torch.zeros(T, N, dtype=torch.bool, device=self.device)
        self.truncated = torch.zeros(T, N, dtype=torch.bool, device=self.device)
        self.bootstrap_values = torch.zeros(T, N, A, **f32)  # V(terminal_state) where truncated, else 0
        # results of compute_returns
        self.advantages = torch.zeros(T, N, A, **f32)
        self.returns = torch.zeros(T, N, A, **f32)
        self.step = 0

    def clear(self) -> None:
        self.step = 0

    def add_policy_step(
        self,
        actor_input: torch.Tensor,  # [N, A, d]
        critic_input: torch.Tensor,  # [N, s]
        choice: torch.Tensor | None,  # [N, A]
        action: torch.Tensor,  # [N, A, C]
        log_prob: torch.Tensor,  # [N, A]
        value: torch.Tensor,  # [N, A]
        choice_logits: torch.Tensor | None,  # [N, A, K]
        action_mean: torch.Tensor,  # [N, A, C]
        action_std: torch.Tensor,  # [N, A, C]
        slot: torch.Tensor | None = None,
    ) -> None:
        """Store one policy step at `self.step`, or at the device index `slot` ([1] int64, set to `self.step` by
        the caller: what a captured graph writes through, learn/graphed_act.py)."""
        self.check_room()
        written = [
            (self.actor_inputs, actor_input),
            (self.critic_inputs, critic_input),
            (self.actions, action),
            (self.log_probs, log_prob),
            (self.values, value),
            (self.action_mean, action_mean),
            (self.action_std, action_std),
        ]
        if self.choices is not None:
            written += [(self.choices, choice), (self.choice_logits, choice_logits)]
        for buffer, value in written:
            if slot is None:
                buffer[self.step].copy_(value)
            else:  # one kernel per buffer, its row read from the device
                buffer.index_copy_(0, slot, value.unsqueeze(0).to(buffer.dtype))

    def check_room(self) -> None:
        if self.step >= self.num_steps:
            raise RuntimeError(f"rollout storage is full ({self.num_steps} steps); call clear() after the update")

    def add_env_step(
        self,
        reward: torch.Tensor,  # [N, A]
        terminated: torch.Tensor,  # [N] bool
        truncated: torch.Tensor,  # [N] bool
        bootstrap_value: torch.Tensor,  # [N, A]: V(terminal_state) where truncated & ~terminated, else 0
    ) -> None:
        t = self.step
        self.rewards[t].copy_(reward)
        self.terminated[t].copy_(terminated)
        self.truncated[t].copy_(truncated)
        self.bootstrap_values[t].copy_(bootstrap_value)
        self.step += 1

    @torch.no_grad()
    def compute_returns(self, last_values: torch.Tensor, gamma: float, lam: float) -> None:
        """GAE(gamma, lam) advantages and returns; last_values [N, A] = V(s_T) of the state after the rollout."""
        if self.step != self.num_steps:
            raise RuntimeError(f"compute_returns needs a full rollout: {self.step} of {self.num_steps} steps stored")
        dones = (self.terminated | self.truncated).unsqueeze(-1)  # [T, N, 1]
        not_done = (~dones).float()
        advantage = torch.zeros_like(last_values)
        for t in reversed(range(self.num_steps)):
            following_values = last_values if t == self.num_steps - 1 else self.values[t + 1]
            next_values = torch.where(dones[t], self.bootstrap_values[t], following_values)
            delta = self.rewards[t] + gamma * next_values - self.values[t]
            advantage = delta + gamma * lam * not_done[t] * advantage
            self.advantages[t] = advantage
        self.returns.copy_(self.advantages + self.values)

    def mini_batches(self, num_mini_batches: int, num_epochs: int) -> Iterator[dict[str, torch.Tensor]]:
        """Shuffled mini-batches of env-steps (all A agents of a world-step stay together, for the critic).

        Yields dicts of tensors with a leading batch dim B = T*N // num_mini_batches. Uses the global
        torch RNG on the storage device (saved in checkpoints, so resumed runs shuffle identically).
        """
        flat = self.flat()
        for index in self.mini_batch_indices(num_mini_batches, num_epochs):
            yield {name: tensor[index] for name, tensor in flat.items()}

    def flat(self) -> dict[str, torch.Tensor]:
        """The rollout's tensors with (T, N) flattened to one env-step dim: views, at fixed addresses."""
        flat = {
            "actor_inputs": self.actor_inputs.flatten(0, 1),
            "critic_inputs": self.critic_inputs.flatten(0, 1),
            "actions": self.actions.flatten(0, 1),
            "log_probs": self.log_probs.flatten(0, 1),
            "values": self.values.flatten(0, 1),
            "advantages": self.advantages.flatten(0, 1),
            "returns": self.returns.flatten(0, 1),
            "action_mean": self.action_mean.flatten(0, 1),
            "action_std": self.action_std.flatten(0, 1),
        }
        if self.choices is not None:
            flat["choices"] = self.choices.flatten(0, 1)
            flat["choice_logits"] = self.choice_logits.flatten(0, 1)
        return flat

    def mini_batch_indices(self, num_mini_batches: int, num_epochs: int) -> Iterator[torch.Tensor]:
        """The env-step indices of each mini-batch, one fresh permutation per epoch (the global torch RNG)."""
        batch_size = self.num_steps * self.num_envs
        if num_mini_batches > batch_size:
            raise ValueError(f"num_mini_batches ({num_mini_batches}) exceeds the rollout's {batch_size} env-steps")
        mini_batch_size = batch_size // num_mini_batches
        for _ in range(num_epochs):
            permutation = torch.randperm(batch_size, device=self.device)
            for i in range(num_mini_batches):
                yield permutation[i * mini_batch_size : (i + 1) * mini_batch_size]
