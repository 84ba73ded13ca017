"""The deterministic actor of a trained ActorCritic as a self-contained nn.Module (what export writes).

forward(obs) -> (rmp_choice [B, A] int64, joint_offsets [B, A, C]) for `ours`, joint_offsets alone otherwise.
The observation normaliser (mean, 1/std, clip) and the appended agent id are part of the module, so its input
is the raw environment observation: [B, 4, obs_dim] per leg for ours / mappo, the critic state [B, state_dim]
for ppo (whose one agent drives all 12 joints; its output is reshaped to [B, 4, 3] like the others').
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from warp_quad.learn.methods import MethodView
from warp_quad.learn.networks import ActorCritic


class _ActorCore(nn.Module):
    """Normalise, append the agent id, run the shared features and the heads' modes."""

    def __init__(self, policy: ActorCritic):
        super().__init__()
        normalizer = policy.obs_normalizer
        self.normalize = bool(policy.normalize_observations)
        self.clip = float(normalizer.clip) if normalizer.clip is not None else float("inf")
        self.register_buffer("obs_mean", normalizer.mean_f32.detach().clone())
        self.register_buffer("obs_inv_std", normalizer.inv_std_f32.detach().clone())
        self.append_agent_id = bool(policy.append_agent_id)
        self.register_buffer("agent_id", policy.agent_id.detach().clone())
        actor = copy.deepcopy(policy.actor)
        self.features = actor.features
        self.mean_head = actor.mean_head
        self.choice_head = actor.choice_head if actor.choice_head is not None else nn.Identity()
        self.has_choice = actor.choice_head is not None
        # the tanh head's deterministic action is b * tanh(mean) (learn/distributions.py)
        self.squash = actor.action_bound is not None
        self.action_bound = float(actor.action_bound) if self.squash else 1.0

    def actor_features(self, actor_obs: torch.Tensor) -> torch.Tensor:
        x = actor_obs
        if self.normalize:
            x = ((x - self.obs_mean) * self.obs_inv_std).clamp(-self.clip, self.clip)
        if self.append_agent_id:
            x = torch.cat([x, self.agent_id.expand(x.shape[0], self.agent_id.shape[0], self.agent_id.shape[1])], dim=-1)
        return self.features(x)  # [B, A, H]

    def continuous_action(self, features: torch.Tensor) -> torch.Tensor:
        mean = self.mean_head(features)
        return self.action_bound * torch.tanh(mean) if self.squash else mean


class HybridActor(_ActorCore):
    """ours: (rmp_choice [B, 4] int64, joint_offsets [B, 4, 3])."""

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        features = self.actor_features(obs)
        return torch.argmax(self.choice_head(features), dim=-1), self.continuous_action(features)


class OffsetsActor(_ActorCore):
    """mappo / ppo: joint_offsets [B, legs, joints per leg] (ppo's [B, 1, 12] reshaped leg-major)."""

    def __init__(self, policy: ActorCritic, legs: int, joints_per_leg: int, state_input: bool):
        super().__init__(policy)
        self.legs, self.joints_per_leg, self.state_input = int(legs), int(joints_per_leg), bool(state_input)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        actor_obs = obs.unsqueeze(1) if self.state_input else obs  # ppo: the one agent sees the state
        offsets = self.continuous_action(self.actor_features(actor_obs))
        return offsets.reshape(obs.shape[0], self.legs, self.joints_per_leg)


def deterministic_actor(policy: ActorCritic, view: MethodView, legs: int = 4) -> nn.Module:
    """The export module of a policy (a copy: later changes to ``policy`` do not reach it), in eval mode on the CPU."""
    policy = copy.deepcopy(policy).cpu().eval()
    if view.has_choice:
        module = HybridActor(policy)
    else:
        module = OffsetsActor(policy, legs, view.action_dim * view.num_agents // legs, state_input=view.state_input)
    return module.eval()
