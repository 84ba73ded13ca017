"""A tiny cooperative multi-agent environment following the learner protocol (docs/LEARNER.md).

Pure torch, batched over N worlds, no physics: it exists so that learner bugs show up in seconds.

Each of A agents steers a point p_i in R^3 after a team goal g that drifts with a per-episode
velocity v. Per step an agent picks a discrete choice k_i and a continuous move u_i in R^3:

    p_i <- p_i + move_scale * clip(u_i, -1, 1) * [k_i == cue_i] + noise,     g <- g + v

cue_i in {0, 1} is a per-agent bit shown in its observation that flips now and then: a wrong choice
stalls the agent (like driving a leg with the wrong RMP), so both heads must be learned. In the
continuous-only action formats every agent counts as choosing right. The team fails (terminated) as
soon as any agent is farther than fail_distance from the goal on some axis; episodes otherwise end
by time-out (truncated) after max_episode_length steps. Per-agent reward: exp(-|g - p_i|_1) for
tracking, plus choice_bonus for a right choice.

Like the real environment it auto-resets finished worlds, reports obs/state from before the reset
in info["terminal_obs"] / info["terminal_state"], and returns views of the same buffers every step.
get_state()/set_state() snapshot everything (including its RNG), so training resumes bit-exactly.
"""

from __future__ import annotations

import torch


class ToyTeamEnv:
    def __init__(
        self,
        num_envs: int = 32,
        num_agents: int = 4,
        device: str = "cpu",
        seed: int = 0,
        max_episode_length: int = 40,
        move_scale: float = 0.1,
        goal_speed: float = 0.05,
        fail_distance: float = 0.6,
        cue_flip_probability: float = 0.1,
        choice_bonus: float = 0.5,
    ):
        self.num_envs = num_envs
        self.num_agents = num_agents
        self.agent_action_dim = 3
        self.num_choices = 2
        self.choice_names = ["stall_if_1", "stall_if_0"]  # names only matter for the metrics columns
        self.agent_names = [f"a{i}" for i in range(num_agents)]
        self.device = torch.device(device)
        self.max_episode_length = max_episode_length
        self.move_scale = move_scale
        self.goal_speed = goal_speed
        self.fail_distance = fail_distance
        self.cue_flip_probability = cue_flip_probability
        self.choice_bonus = choice_bonus
        self.obs_dim = 3 + 3 + 1 + num_agents  # goal offset, goal velocity, cue, one-hot agent id
        self.state_dim = 3 * num_agents + 3 + num_agents  # every offset, goal velocity, every cue
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)

        N, A, f32 = num_envs, num_agents, dict(device=self.device, dtype=torch.float32)
        self.offset = torch.zeros(N, A, 3, **f32)  # g - p_i
        self.goal_velocity = torch.zeros(N, 3, **f32)
        self.cue = torch.zeros(N, A, dtype=torch.long, device=self.device)
        self.step_count = torch.zeros(N, dtype=torch.long, device=self.device)
        # output buffers: returned every step (views, overwritten in place)
        self.obs = torch.zeros(N, A, self.obs_dim, **f32)
        self.state = torch.zeros(N, self.state_dim, **f32)
        self.reward = torch.zeros(N, A, **f32)
        self.terminated = torch.zeros(N, dtype=torch.bool, device=self.device)
        self.truncated = torch.zeros(N, dtype=torch.bool, device=self.device)
        self.terminal_obs = torch.zeros_like(self.obs)
        self.terminal_state = torch.zeros_like(self.state)
        self.tracking_reward = torch.zeros(N, **f32)
        self.choice_reward = torch.zeros(N, **f32)
        self.agent_id = torch.eye(A, **f32)

    # ----------------------------------------------------------------------------------- internals

    def _rand(self, *shape) -> torch.Tensor:
        return torch.rand(*shape, generator=self.generator, device=self.device)

    def _reset_worlds(self, mask: torch.Tensor) -> None:
        N, A = self.num_envs, self.num_agents
        m3 = mask.view(N, 1, 1)
        self.offset.copy_(torch.where(m3, (self._rand(N, A, 3) * 2 - 1) * 0.3, self.offset))
        self.goal_velocity.copy_(
            torch.where(mask.view(N, 1), (self._rand(N, 3) * 2 - 1) * self.goal_speed, self.goal_velocity)
        )
        self.cue.copy_(torch.where(mask.view(N, 1), (self._rand(N, A) < 0.5).long(), self.cue))
        self.step_count.masked_fill_(mask, 0)

    def _write_observations(self) -> None:
        N, A = self.num_envs, self.num_agents
        cue_sign = self.cue.float() * 2 - 1  # [N, A]
        self.obs[..., 0:3] = self.offset
        self.obs[..., 3:6] = self.goal_velocity.unsqueeze(1)
        self.obs[..., 6] = cue_sign
        self.obs[..., 7:] = self.agent_id
        self.state[:, : 3 * A] = self.offset.reshape(N, 3 * A)
        self.state[:, 3 * A : 3 * A + 3] = self.goal_velocity
        self.state[:, 3 * A + 3 :] = cue_sign

    def _parse_actions(self, actions) -> tuple[torch.Tensor, torch.Tensor]:
        N, A = self.num_envs, self.num_agents
        if isinstance(actions, tuple):
            choice, move = actions
            if tuple(choice.shape) != (N, A) or tuple(move.shape) != (N, A, 3):
                raise ValueError(
                    f"hybrid actions must be (choice [{N},{A}], move [{N},{A},3]), got {tuple(choice.shape)}, "
                    f"{tuple(move.shape)}"
                )
            return choice.long() == self.cue, move
        if tuple(actions.shape) == (N, A * 3):
            actions = actions.view(N, A, 3)
        if tuple(actions.shape) != (N, A, 3):
            raise ValueError(f"continuous actions must be [{N},{A},3] or [{N},{A * 3}], got {tuple(actions.shape)}")
        return torch.ones(N, A, dtype=torch.bool, device=self.device), actions

    # ----------------------------------------------------------------------------------- protocol

    def reset(self):
        self._reset_worlds(torch.ones(self.num_envs, dtype=torch.bool, device=self.device))
        self._write_observations()
        return self.obs, self.state

    def step(self, actions):
        right_choice, move = self._parse_actions(actions)
        noise = (self._rand(self.num_envs, self.num_agents, 3) * 2 - 1) * 0.01
        step = self.move_scale * move.clamp(-1.0, 1.0) * right_choice.unsqueeze(-1).float()
        self.offset.add_(self.goal_velocity.unsqueeze(1) - step + noise)
        self.step_count += 1

        tracking = torch.exp(-self.offset.abs().sum(dim=-1))  # [N, A]
        bonus = self.choice_bonus * right_choice.float()
        self.reward.copy_(tracking + bonus)
        self.tracking_reward.copy_(tracking.sum(dim=-1))
        self.choice_reward.copy_(bonus.sum(dim=-1))
        self.terminated.copy_((self.offset.abs() > self.fail_distance).flatten(1).any(dim=-1))
        self.truncated.copy_(self.step_count >= self.max_episode_length)
        flips = self._rand(self.num_envs, self.num_agents) < self.cue_flip_probability
        self.cue.copy_(torch.where(flips, 1 - self.cue, self.cue))

        self._write_observations()
        self.terminal_obs.copy_(self.obs)
        self.terminal_state.copy_(self.state)
        episode_length = self.step_count.clone()
        self._reset_worlds(self.terminated | self.truncated)
        self._write_observations()
        info = {
            "terminal_obs": self.terminal_obs,
            "terminal_state": self.terminal_state,
            "episode_length": episode_length,
            "reward_terms": {"tracking": self.tracking_reward, "choice": self.choice_reward},
        }
        return self.obs, self.state, self.reward, self.terminated, self.truncated, info

    def get_state(self) -> dict:
        return {
            "offset": self.offset.clone(),
            "goal_velocity": self.goal_velocity.clone(),
            "cue": self.cue.clone(),
            "step_count": self.step_count.clone(),
            "generator": self.generator.get_state(),
        }

    def set_state(self, state: dict) -> None:
        self.offset.copy_(state["offset"])
        self.goal_velocity.copy_(state["goal_velocity"])
        self.cue.copy_(state["cue"])
        self.step_count.copy_(state["step_count"])
        self.generator.set_state(state["generator"].cpu())
        self._write_observations()
