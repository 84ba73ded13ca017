"""How each method sees the environment: the only place where ours / mappo / ppo differ.

The environment protocol (docs/LEARNER.md) is multi-agent: obs [N, A_env, d], state [N, s],
reward [N, A_env]. A method maps it onto the learner's agents and back:

| method | learner agents | actor input        | heads                 | env action                 | reward per agent |
|--------|----------------|--------------------|-----------------------|----------------------------|------------------|
| ours   | A_env          | obs [N, A, d]      | choice K + C cont.    | (choice [N,A], u [N,A,C])  | team or own      |
| mappo  | A_env          | obs [N, A, d]      | C continuous          | u [N, A, C]                | team or own      |
| ppo    | 1              | state [N, 1, s]    | A_env*C continuous    | u [N, A_env*C]             | team (sum)       |
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from warp_quad.learn.config import METHODS, REWARD_MODES


@dataclass(frozen=True)
class MethodView:
    """The learner-side shapes of one method on one environment, and the three conversions."""

    method: str
    num_agents: int  # learner agents A
    obs_dim: int  # actor input features per agent (before any appended agent id)
    state_dim: int
    num_choices: int  # 0: continuous only
    action_dim: int  # continuous outputs per learner agent
    team_reward: bool

    @property
    def num_values(self) -> int:
        return 1 if self.team_reward else self.num_agents

    def actor_obs(self, obs: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """[N, A, obs_dim] actor input (a view where possible; the storage copies it)."""
        return state.unsqueeze(1) if self.method == "ppo" else obs

    def agent_rewards(self, reward: torch.Tensor) -> torch.Tensor:
        """Env reward [N, A_env] -> per-learner-agent reward [N, A]."""
        if self.team_reward:
            return reward.sum(dim=-1, keepdim=True).expand(-1, self.num_agents)
        return reward

    def env_actions(self, choice: torch.Tensor | None, continuous: torch.Tensor):
        """Learner actions -> the action format env.step accepts for this method."""
        if self.method == "ours":
            return choice, continuous
        if self.method == "ppo":
            return continuous.reshape(continuous.shape[0], -1)  # [N, 1, A_env*C] -> [N, A_env*C]
        return continuous


def method_view(method: str, env, reward_mode: str = "team", default_num_choices: int = 2) -> MethodView:
    """Build the MethodView of `method` for an environment following the learner protocol."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; allowed: {', '.join(METHODS)}")
    if reward_mode not in REWARD_MODES:
        raise ValueError(f"unknown reward_mode {reward_mode!r}; allowed: {', '.join(REWARD_MODES)}")
    for attr in ("num_envs", "num_agents", "obs_dim", "state_dim"):
        if not hasattr(env, attr):
            raise TypeError(f"environment {type(env).__name__} lacks the protocol attribute {attr!r} (see docs/LEARNER.md)")
    env_agents = int(env.num_agents)
    agent_action_dim = int(getattr(env, "agent_action_dim", 3))
    if method == "ppo":
        return MethodView("ppo", 1, int(env.state_dim), int(env.state_dim), 0, env_agents * agent_action_dim, True)
    num_choices = int(getattr(env, "num_choices", default_num_choices)) if method == "ours" else 0
    return MethodView(
        method, env_agents, int(env.obs_dim), int(env.state_dim), num_choices, agent_action_dim, reward_mode == "team"
    )
