"""How each method sees the environment: the only place where ours / mappo / ppo differ.

The environment protocol (docs/LEARNER.md) is multi-agent: obs [N, A_env, d], state [N, s],
reward [N, A_env]. A method maps it onto the learner's agents and back:

| method | learner agents | actor input        | heads                 | env action                 | reward per agent |
|--------|----------------|--------------------|-----------------------|----------------------------|------------------|
| ours   | A_env          | obs [N, A, d]      | choice K + C cont.    | (choice [N,A], u [N,A,C])  | team or own      |
| mappo  | A_env          | obs [N, A, d]      | C continuous          | u [N, A, C]                | team or own      |
| ppo    | 1              | state [N, 1, s]    | A_env*C continuous    | u [N, A_env*C]             | team (sum)       |

Code elsewhere asks a method what it is (`has_choice`, `state_input`, `env_action_mode`) through MethodView or,
with only a method's name at hand (an exported policy, an evaluation record), through `method_traits`; it never
compares method names itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from warp_quad.learn.config import ENV_ACTION_MODE, METHODS, REWARD_MODES


@dataclass(frozen=True)
class MethodTraits:
    """What differs per method beyond the shapes: the discrete RMP-choice head, the actor's input, the env's actions."""

    has_choice: bool  # an RMP choice per leg (the discrete head): the env runs the RMP layer and reports the choice
    state_input: bool  # the actor sees the critic state (ppo's one agent), not the per-leg observations
    env_action_mode: str  # env.action.mode the method needs ("ours": choice + offsets, "offsets")


def method_traits(method: str) -> MethodTraits:
    """The traits of a learning method; any other policy (scripted, the MPC) has neither choice nor state input."""
    if method not in METHODS:
        return MethodTraits(has_choice=False, state_input=False, env_action_mode="offsets")
    return MethodTraits(
        has_choice=method == "ours", state_input=method == "ppo", env_action_mode=ENV_ACTION_MODE[method]
    )


def records_choice(method: str) -> bool:
    """Whether an evaluation of a policy of ``method`` records the RMP choice (the rmp_frac_* metrics)."""
    return method_traits(method).has_choice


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

    @property
    def traits(self) -> MethodTraits:
        return method_traits(self.method)

    @property
    def has_choice(self) -> bool:
        """The discrete RMP-choice head: the env runs the RMP layer, evaluations record the choice."""
        return self.traits.has_choice

    @property
    def records_choice(self) -> bool:
        return self.traits.has_choice

    @property
    def state_input(self) -> bool:
        """The actor's input is the critic state (one agent), not the per-leg observations."""
        return self.traits.state_input

    @property
    def env_action_mode(self) -> str:
        return self.traits.env_action_mode

    def actor_obs(self, obs: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """[N, A, obs_dim] actor input (a view where possible; the storage copies it)."""
        return state.unsqueeze(1) if self.state_input else obs

    def agent_rewards(self, reward: torch.Tensor) -> torch.Tensor:
        """Env reward [N, A_env] -> per-learner-agent reward [N, A]."""
        if self.team_reward:
            return reward.sum(dim=-1, keepdim=True).expand(-1, self.num_agents)
        return reward

    def env_actions(self, choice: torch.Tensor | None, continuous: torch.Tensor):
        """Learner actions -> the action format env.step accepts for this method."""
        if self.has_choice:
            return choice, continuous
        if self.state_input:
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
            raise TypeError(
                f"environment {type(env).__name__} lacks the protocol attribute {attr!r} (see docs/LEARNER.md)"
            )
    env_agents = int(env.num_agents)
    agent_action_dim = int(getattr(env, "agent_action_dim", 3))
    if method == "ppo":
        return MethodView("ppo", 1, int(env.state_dim), int(env.state_dim), 0, env_agents * agent_action_dim, True)
    num_choices = int(getattr(env, "num_choices", default_num_choices)) if method == "ours" else 0
    return MethodView(
        method, env_agents, int(env.obs_dim), int(env.state_dim), num_choices, agent_action_dim, reward_mode == "team"
    )
