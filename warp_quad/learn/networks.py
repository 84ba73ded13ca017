"""Networks: the multi-head actor (decentralised, one per agent) and the centralised critic.

Actor, per agent i: features = MLP(o_i [, one-hot i]) shared by two heads,
  - a categorical head: logits over the K discrete choices (the RMP that drives the leg),
  - a Gaussian head: the mean of the C continuous outputs (the leg's joint offsets), with a learned,
    state-independent std, either rsl_rl's free log-std (`std_mode="free"`) or squashed into [min_std, max_std]
    (`std_mode="bounded"`); with an action bound b the env receives b * tanh(u) (a tanh-squashed Gaussian,
    learn/distributions.py), else u itself; docs/LEARNER.md says which and why.
With num_choices = 0 the actor is continuous only (the mappo / ppo baselines).

Parameter sharing. Default: one parameter set for all agents (`shared=True`); the legs are the
same 3-DOF subsystem up to mirroring, sharing quadruples the data per weight, and the agent id tells
the network which leg it drives (the warp_quad env's observations already hold a one-hot leg
id, so the learner appends one only when the observation lacks it; see `ActorCritic`). Setting
`shared=False` gives every agent its own weights, evaluated batched: each layer is a stack of A
weight matrices applied with one einsum over [..., A, in] (no Python loop over agents).

Critic: MLP(global state) -> one value per value head (1 for a team reward, A for per-agent rewards).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch
from torch import nn

from warp_quad.learn.config import LearnerConfig, initial_std
from warp_quad.learn.distributions import HybridDistribution
from warp_quad.learn.normalization import RunningMeanStd

LEARNER_DEFAULTS = LearnerConfig()  # the std settings' defaults are the learner's (one default)
_ACTIVATIONS = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh, "selu": nn.SELU, "lrelu": nn.LeakyReLU}


def activation_module(name: str) -> nn.Module:
    if name not in _ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}; allowed: {', '.join(_ACTIVATIONS)}")
    return _ACTIVATIONS[name]()


class StackedLinear(nn.Module):
    """`num_agents` independent linear layers applied in one batched contraction.

    x [..., A, in] -> [..., A, out] with y[..., a, :] = x[..., a, :] @ W[a] + b[a].
    """

    def __init__(self, num_agents: int, in_features: int, out_features: int, gain: float = math.sqrt(2.0)):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(num_agents, in_features, out_features))
        self.bias = nn.Parameter(torch.zeros(num_agents, out_features))
        for a in range(num_agents):  # construction only
            nn.init.orthogonal_(self.weight.data[a].T, gain=gain)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.einsum("...ai,aio->...ao", x, self.weight) + self.bias


def _linear(in_features: int, out_features: int, gain: float) -> nn.Linear:
    layer = nn.Linear(in_features, out_features)
    nn.init.orthogonal_(layer.weight, gain=gain)
    nn.init.zeros_(layer.bias)
    return layer


def agent_layer(num_agents: int, shared: bool, in_features: int, out_features: int, gain: float) -> nn.Module:
    """A linear layer over [..., A, in]: one weight for all agents, or one per agent."""
    if shared:
        return _linear(in_features, out_features, gain)
    return StackedLinear(num_agents, in_features, out_features, gain)


def agent_mlp(
    num_agents: int, shared: bool, in_features: int, hidden_dims: list[int], activation: str
) -> nn.Sequential:
    """Hidden layers (each followed by the activation) over [..., A, in] -> [..., A, hidden_dims[-1]]."""
    layers: list[nn.Module] = []
    width = in_features
    for hidden in hidden_dims:
        layers += [agent_layer(num_agents, shared, width, hidden, math.sqrt(2.0)), activation_module(activation)]
        width = hidden
    return nn.Sequential(*layers)


class MultiHeadActor(nn.Module):
    """Decentralised actor for A agents: obs [..., A, in_dim] -> HybridDistribution over [..., A].

    std_mode "bounded": log std = log min_std + (log max_std - log min_std) * sigmoid(std_param), so no
    gradient (an entropy bonus over actions the env clips included) can move the std out of [min_std, max_std];
    "free": std_param is the log std itself (rsl_rl), unbounded. The std settings and their default are
    LearnerConfig's, checked there (`LearnerConfig.validate`): the actor is built from a validated config's
    `policy_spec` or from a checkpoint's.
    """

    def __init__(
        self,
        num_agents: int,
        in_dim: int,
        num_choices: int,
        action_dim: int,
        hidden_dims: list[int],
        activation: str = "elu",
        shared: bool = True,
        init_noise_std: float = LEARNER_DEFAULTS.init_noise_std,
        std_mode: str = LEARNER_DEFAULTS.std_mode,
        min_std: float = LEARNER_DEFAULTS.min_std,
        max_std: float = LEARNER_DEFAULTS.max_std,
        action_bound: float | None = None,
    ):
        super().__init__()
        if action_bound is not None and not action_bound > 0:
            raise ValueError(f"action_bound must be positive or None, got {action_bound!r}")
        self.action_bound = None if action_bound is None else float(action_bound)
        start_std = initial_std(init_noise_std, action_bound)
        self.num_agents = num_agents
        self.in_dim = in_dim
        self.num_choices = num_choices
        self.action_dim = action_dim
        self.shared = shared
        self.features = agent_mlp(num_agents, shared, in_dim, hidden_dims, activation)
        # small output gains: initial policy ~ uniform over choices, continuous mean ~ 0 (CleanRL / MAPPO init)
        self.choice_head = (
            agent_layer(num_agents, shared, hidden_dims[-1], num_choices, 0.01) if num_choices > 0 else None
        )
        self.mean_head = agent_layer(num_agents, shared, hidden_dims[-1], action_dim, 0.01)
        std_rows = 1 if shared else num_agents
        self.std_mode = std_mode
        self.log_min_std, self.log_max_std = math.log(min_std), math.log(max_std)
        if std_mode == "bounded":
            fraction = (math.log(start_std) - self.log_min_std) / (self.log_max_std - self.log_min_std)
            initial = math.log(fraction / (1.0 - fraction))  # sigmoid^-1: the std starts at start_std
        else:
            initial = math.log(start_std)
        self.std_param = nn.Parameter(torch.full((std_rows, action_dim), initial))

    def log_std(self) -> torch.Tensor:
        """[1 or A, C] log standard deviation of the Gaussian head."""
        if self.std_mode == "free":
            return self.std_param
        return self.log_min_std + (self.log_max_std - self.log_min_std) * torch.sigmoid(self.std_param)

    def forward(self, actor_obs: torch.Tensor) -> HybridDistribution:
        features = self.features(actor_obs)  # [..., A, H]
        logits = None if self.choice_head is None else self.choice_head(features)  # [..., A, K]
        mean = self.mean_head(features)  # [..., A, C]
        return HybridDistribution(logits, mean, self.log_std().exp().expand_as(mean), self.action_bound)

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        # checkpoints from before the std modes stored the free log std as `log_std`
        legacy = state_dict.pop(prefix + "log_std", None)
        if legacy is not None and prefix + "std_param" not in state_dict:
            state_dict[prefix + "std_param"] = legacy
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)


class CentralisedCritic(nn.Module):
    """state [..., s] -> values [..., num_values]."""

    def __init__(self, state_dim: int, num_values: int, hidden_dims: list[int], activation: str = "elu"):
        super().__init__()
        layers: list[nn.Module] = []
        width = state_dim
        for hidden in hidden_dims:
            layers += [_linear(width, hidden, math.sqrt(2.0)), activation_module(activation)]
            width = hidden
        layers.append(_linear(width, num_values, 1.0))
        self.net = nn.Sequential(*layers)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.net(state)


@dataclass
class PolicySpec:
    """The ActorCritic's settings, the one object the network settings reach it as; a checkpoint stores it as the
    mapping `policy_spec` (`to_dict`). The std settings' defaults are the learner's, and LearnerConfig checks them."""

    num_agents: int
    obs_dim: int
    state_dim: int
    num_choices: int
    action_dim: int
    num_values: int
    actor_hidden_dims: list[int]
    critic_hidden_dims: list[int]
    activation: str = "elu"
    share_actor_parameters: bool = True
    append_agent_id: bool = False
    init_noise_std: float = LEARNER_DEFAULTS.init_noise_std
    std_mode: str = LEARNER_DEFAULTS.std_mode
    min_std: float = LEARNER_DEFAULTS.min_std
    max_std: float = LEARNER_DEFAULTS.max_std
    action_bound: float | None = None
    """Bound b of the tanh head (the env receives b * tanh(u)); None: the plain Gaussian head."""
    normalize_observations: bool = True
    observation_clip: float = 10.0

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


class ActorCritic(nn.Module):
    """Everything a policy needs at run time: input normalisers, agent-id input, actor and critic.

    actor_obs [N, A, obs_dim] and state [N, s] are raw environment tensors; `actor_input` /
    `critic_input` normalise them (updating the running statistics when asked) and append the one-hot
    agent id after normalisation when `append_agent_id`.
    """

    def __init__(self, spec: PolicySpec):
        super().__init__()
        self.spec = spec
        self.num_agents = spec.num_agents
        self.obs_dim = spec.obs_dim
        self.state_dim = spec.state_dim
        self.num_choices = spec.num_choices
        self.action_dim = spec.action_dim
        self.num_values = spec.num_values
        self.append_agent_id = spec.append_agent_id
        self.normalize_observations = spec.normalize_observations
        # statistics are shared across agents (one feature layout for all legs)
        self.obs_normalizer = RunningMeanStd(spec.obs_dim, clip=spec.observation_clip)
        self.state_normalizer = RunningMeanStd(spec.state_dim, clip=spec.observation_clip)
        self.register_buffer("agent_id", torch.eye(spec.num_agents))
        self.actor = MultiHeadActor(
            spec.num_agents,
            spec.obs_dim + (spec.num_agents if spec.append_agent_id else 0),
            spec.num_choices,
            spec.action_dim,
            spec.actor_hidden_dims,
            activation=spec.activation,
            shared=spec.share_actor_parameters,
            init_noise_std=spec.init_noise_std,
            std_mode=spec.std_mode,
            min_std=spec.min_std,
            max_std=spec.max_std,
            action_bound=spec.action_bound,
        )
        self.critic = CentralisedCritic(spec.state_dim, spec.num_values, spec.critic_hidden_dims, spec.activation)

    def actor_input(self, actor_obs: torch.Tensor, update_stats: bool = False) -> torch.Tensor:
        if self.normalize_observations:
            if update_stats:
                self.obs_normalizer.update(actor_obs)
            actor_obs = self.obs_normalizer(actor_obs)
        if self.append_agent_id:
            agent_id = self.agent_id.expand(*actor_obs.shape[:-2], self.num_agents, self.num_agents)
            actor_obs = torch.cat([actor_obs, agent_id], dim=-1)
        return actor_obs

    def critic_input(self, state: torch.Tensor, update_stats: bool = False) -> torch.Tensor:
        if self.normalize_observations:
            if update_stats:
                self.state_normalizer.update(state)
            state = self.state_normalizer(state)
        return state

    def values(self, critic_input: torch.Tensor) -> torch.Tensor:
        """Critic output [..., A] (normalised-value space), broadcast from a single team value if needed."""
        values = self.critic(critic_input)
        return values.expand(*values.shape[:-1], self.num_agents)

    @torch.no_grad()
    def act_inference(self, actor_obs: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor]:
        """Deterministic action (mode of both heads) for evaluation; no statistics are updated."""
        return self.actor(self.actor_input(actor_obs)).mode()


# what a stored policy spec without the key was trained with: the free log-std and the plain Gaussian head
LEGACY_SPEC_DEFAULTS = {"std_mode": "free", "action_bound": None}


def complete_policy_spec(spec: dict) -> dict:
    """A stored `policy_spec` with the keys older checkpoints lack filled in as those checkpoints were trained."""
    return {**LEGACY_SPEC_DEFAULTS, **spec}


def policy_spec(learner: LearnerConfig, view, append_agent_id: bool) -> PolicySpec:
    """The network settings of a run: the sizes from the method's view of the env, the rest from `learner`."""
    return PolicySpec(
        num_agents=view.num_agents,
        obs_dim=view.obs_dim,
        state_dim=view.state_dim,
        num_choices=view.num_choices,
        action_dim=view.action_dim,
        num_values=view.num_values,
        actor_hidden_dims=list(learner.actor_hidden_dims),
        critic_hidden_dims=list(learner.critic_hidden_dims),
        activation=learner.activation,
        share_actor_parameters=learner.share_actor_parameters,
        append_agent_id=append_agent_id,
        init_noise_std=learner.init_noise_std,
        std_mode=learner.std_mode,
        min_std=learner.min_std,
        max_std=learner.max_std,
        action_bound=learner.action_bound if learner.distribution == "tanh" else None,
        normalize_observations=learner.normalize_observations,
        observation_clip=learner.observation_clip,
    )


def stored_policy_spec(spec: dict) -> PolicySpec:
    """The PolicySpec of a checkpoint's `policy_spec` mapping (older ones completed as they were trained)."""
    return PolicySpec(**complete_policy_spec(spec))


def build_policy(spec: PolicySpec | dict, device: torch.device | str) -> ActorCritic:
    """An ActorCritic of its settings, or of a checkpoint's stored `policy_spec` mapping."""
    return ActorCritic(spec if isinstance(spec, PolicySpec) else stored_policy_spec(spec)).to(device)


def agent_id_column(actor_obs: torch.Tensor) -> int | None:
    """First column of a one-hot agent-id block in every agent's observation [N, A, d], or None.

    The warp_quad env puts the leg id at columns 31-34 of its 36 features; a toy env may put it last.
    """
    num_agents, obs_dim = actor_obs.shape[-2], actor_obs.shape[-1]
    if num_agents < 2:
        return None
    eye = torch.eye(num_agents, device=actor_obs.device, dtype=actor_obs.dtype)
    for start in range(obs_dim - num_agents + 1):  # construction time only
        if bool(torch.all(actor_obs[..., start : start + num_agents] == eye).item()):
            return start
    return None
