"""Learner and training-run configuration: dataclasses with defaults, validated on construction.

Defaults follow rsl_rl / legged_gym's ANYmal C PPO settings for 4096 worlds on a GPU
(`for_device("cuda:0")`) and a scaled-down variant for the 2-core CPU (`for_device("cpu")`).
A run's resolved config is written to `<run_dir>/config.yaml` and can be passed back with
`--config` to repeat the run. Dicts, YAML and `key=value` overrides go through the one config mechanism
(`warp_quad.utils.config`) that the env's configs use too; `TrainConfig.env` holds the changes a run makes to
the env's `EnvConfig`, and `env_config(cfg)` the EnvConfig a run builds its env from.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import yaml

from warp_quad.env.config import TASKS, EnvConfig
from warp_quad.utils.config import (
    ConfigError,
    apply_overrides,
    changes_of,
    check_choice,
    check_nonnegative,
    check_positive,
    check_positive_int,
    from_dict,
    is_integer,
    is_number,
    merge,
    nest,
    parse_override,
    require,
    to_dict,
)
from warp_quad.utils.devices import canonical_device

METHODS = ("ours", "mappo", "ppo")
SCHEDULES = ("adaptive", "fixed")
ACTIVATIONS = ("elu", "relu", "tanh", "selu", "lrelu")
AGENT_ID_MODES = ("auto", "always", "never")
REWARD_MODES = ("team", "agent")
STD_MODES = ("bounded", "free")
DISTRIBUTIONS = ("tanh", "gaussian")
PRECISIONS = ("tf32", "bf16", "fp32")


def initial_std(init_noise_std: float, action_bound: float | None) -> float:
    """The Gaussian's initial std: init_noise_std is the initial noise of the env's action, and near u = 0 the tanh
    head's action b * tanh(u) moves b times as far as u, so its u starts at init_noise_std / b."""
    return init_noise_std if action_bound is None else init_noise_std / action_bound


@dataclass
class LearnerConfig:
    """PPO / MAPPO hyper-parameters (rsl_rl names where rsl_rl has the same knob)."""

    num_steps_per_env: int = 24
    """Rollout length T per iteration, in control steps per world."""
    num_learning_epochs: int = 5
    """Passes over the rollout per update."""
    num_mini_batches: int = 4
    """Mini-batches per epoch (the rollout's T*N env-steps are split evenly)."""
    learning_rate: float = 1e-3
    """Initial Adam learning rate (changed by the KL schedule when schedule="adaptive")."""
    schedule: str = "adaptive"
    """"adaptive": rsl_rl's KL-driven learning rate; "fixed": constant learning rate."""
    desired_kl: float = 0.01
    """Target KL(old || new) per mini-batch for the adaptive schedule."""
    min_learning_rate: float = 1e-5
    """Lower bound of the adaptive learning rate."""
    max_learning_rate: float = 1e-2
    """Upper bound of the adaptive learning rate."""
    gamma: float = 0.99
    """Discount factor."""
    lam: float = 0.95
    """GAE lambda."""
    clip_param: float = 0.2
    """PPO ratio clip (also the value clip when use_clipped_value_loss)."""
    value_loss_coef: float = 1.0
    """Weight of the value loss in the total loss."""
    use_clipped_value_loss: bool = True
    """Clip the value prediction around the rollout's value (MAPPO / rsl_rl)."""
    entropy_coef_continuous: float = 0.01
    """Entropy bonus weight of the Gaussian head (legged_gym: 0.01)."""
    entropy_coef_discrete: float = 0.01
    """Entropy bonus weight of the categorical (RMP choice) head."""
    max_grad_norm: float = 1.0
    """Global gradient-norm clip."""
    normalize_advantages: bool = True
    """Standardise advantages over the whole rollout before the update."""
    actor_hidden_dims: list[int] = field(default_factory=lambda: [512, 256, 128])
    """Hidden sizes of the actor's shared feature extractor."""
    critic_hidden_dims: list[int] = field(default_factory=lambda: [512, 256, 128])
    """Hidden sizes of the centralised critic."""
    activation: str = "elu"
    """Hidden activation."""
    distribution: str = "tanh"
    """Continuous head: "tanh" (the env receives action_bound * tanh(u), u Gaussian; log-probability and entropy
    are those of the squashed action, so the entropy bonus cannot push mass past the action range) or
    "gaussian" (the env receives u itself; use with std_mode=bounded or entropy_coef_continuous=0)."""
    action_bound: float = 2.0
    """Bound b of the tanh head's actions, in policy action units (times env.sim.action_scale rad)."""
    init_noise_std: float = 1.0
    """Initial exploration noise of the env's action: the std of the Gaussian head (learned, state independent);
    for the tanh head u starts at init_noise_std / action_bound, so that b * tanh(u) starts as noisy near 0."""
    std_mode: str = "free"
    """"free": rsl_rl's unbounded log-std; "bounded": the learned std is squashed into [min_std, max_std] (a
    sigmoid of the parameter, in log space). A free std with the plain gaussian head and an entropy bonus ran
    away to std 188 at 4096 worlds; the tanh head's entropy has a maximum, so it needs no bound."""
    min_std: float = 0.05
    """Lower bound of the Gaussian head's std with std_mode=bounded."""
    max_std: float = 1.2
    """Upper bound of the Gaussian head's std with std_mode=bounded (just above init_noise_std)."""
    precision: str = "tf32"
    """Matrix products of the networks on CUDA: "tf32" (TensorFloat-32 matmuls), "bf16" (autocast to bfloat16),
    "fp32" (full float32). The CPU always computes in float32."""
    share_actor_parameters: bool = True
    """One actor network for all agents (agent id as input) instead of one parameter set per agent."""
    agent_id_input: str = "auto"
    """Append a one-hot agent id to shared-actor inputs: "auto" (only if the obs does not already end
    with one), "always", "never". Ignored for separate per-agent parameters unless "always"."""
    normalize_observations: bool = True
    """Running mean/std normalisation of actor observations and critic states."""
    observation_clip: float = 10.0
    """Clip of the normalised observations."""
    normalize_values: bool = True
    """MAPPO-style running normalisation of value targets (critic predicts normalised returns)."""
    value_norm_beta: float = 0.99
    """EMA factor of the value normaliser, one update per iteration (debiased as in MAPPO)."""
    reward_mode: str = "team"
    """"team": every agent gets the sum of the per-agent rewards (the paper's R, one critic output);
    "agent": each agent learns from its own reward (one critic output per agent)."""
    num_choices: int = 2
    """Discrete choices per agent for method "ours" when the env does not set env.num_choices."""
    save_interval: int = 50
    """Write a checkpoint every this many iterations (and always at the end)."""

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise ConfigError naming the first bad field (run on construction; again by the runner)."""
        for name in ("num_steps_per_env", "num_learning_epochs", "num_mini_batches", "save_interval"):
            check_positive_int(f"learner.{name}", getattr(self, name))
        for name in (
            "learning_rate",
            "desired_kl",
            "min_learning_rate",
            "max_learning_rate",
            "clip_param",
            "max_grad_norm",
            "init_noise_std",
            "observation_clip",
        ):
            check_positive(f"learner.{name}", getattr(self, name))
        for name in ("value_loss_coef", "entropy_coef_continuous", "entropy_coef_discrete"):
            check_nonnegative(f"learner.{name}", getattr(self, name))
        check_choice("learner.schedule", self.schedule, SCHEDULES)
        check_choice("learner.activation", self.activation, ACTIVATIONS)
        check_choice("learner.agent_id_input", self.agent_id_input, AGENT_ID_MODES)
        check_choice("learner.reward_mode", self.reward_mode, REWARD_MODES)
        check_choice("learner.std_mode", self.std_mode, STD_MODES)
        check_choice("learner.distribution", self.distribution, DISTRIBUTIONS)
        check_choice("learner.precision", self.precision, PRECISIONS)
        check_positive("learner.action_bound", self.action_bound)
        for name in ("min_std", "max_std"):
            check_positive(f"learner.{name}", getattr(self, name))
        start = initial_std(self.init_noise_std, self.action_bound if self.distribution == "tanh" else None)
        require(
            self.std_mode != "bounded" or self.min_std < start < self.max_std,
            f"learner.std_mode=bounded needs min_std < initial std < max_std, got {self.min_std} < {start} < "
            f"{self.max_std} (the initial std is init_noise_std, divided by action_bound for the tanh head)",
        )
        for name in ("gamma", "lam", "value_norm_beta"):
            value = getattr(self, name)
            require(
                is_number(value) and 0.0 <= value <= 1.0, f"learner.{name} must be a number in [0, 1], got {value!r}"
            )
        require(
            self.min_learning_rate <= self.max_learning_rate,
            f"learner.min_learning_rate ({self.min_learning_rate}) exceeds max_learning_rate "
            f"({self.max_learning_rate})",
        )
        require(
            is_integer(self.num_choices) and self.num_choices >= 2,
            f"learner.num_choices must be an integer >= 2, got {self.num_choices!r}",
        )
        for name in ("actor_hidden_dims", "critic_hidden_dims"):
            dims = getattr(self, name)
            require(
                isinstance(dims, (list, tuple)) and len(dims) > 0 and all(is_integer(d) and d > 0 for d in dims),
                f"learner.{name} must be a non-empty list of positive integers, got {dims!r}",
            )
        for name in (
            "use_clipped_value_loss",
            "normalize_advantages",
            "share_actor_parameters",
            "normalize_observations",
            "normalize_values",
        ):
            require(
                isinstance(getattr(self, name), bool),
                f"learner.{name} must be true or false, got {getattr(self, name)!r}",
            )


@dataclass
class TrainConfig:
    """One training run: task, method, scale, seed and where results go."""

    task: str = "walk4"
    """Task name: walk4 | walk3 | walk2 | walk1."""
    method: str = "ours"
    """"ours" (4 agents, RMP choice + joint offsets), "mappo" (4 agents, joint offsets only),
    "ppo" (1 agent on the global state, 12 joint offsets, team reward)."""
    device: str = "cpu"
    """Torch/Warp device of environment and learner: "cpu" or "cuda:N"."""
    num_envs: int = 128
    """Number of simulated worlds."""
    max_samples: int = 230_400
    """Environment samples (world control steps, summed over worlds) to train for."""
    seed: int = 0
    """Seed of torch, numpy, python's random and the environment."""
    run_dir: str = ""
    """Directory for config.yaml, metrics.csv, TensorBoard events and checkpoints/;
    empty: runs/<task>_<method>_seed<seed>."""
    progress: bool = True
    """Show a tqdm progress bar."""
    episode_window: int = 100
    """Episode statistics (length, return, success) are means over the last this many finished episodes
    (rsl_rl: 100)."""
    torch_threads: int = 1
    """torch CPU threads on device "cpu" (1 is fastest for these small networks, more so on shared cores;
    0 keeps torch's default)."""
    env: dict = field(default_factory=dict)
    """Changes to the environment's EnvConfig (e.g. env.sim.decimation=11, env.randomization.enabled=false), a
    nested mapping checked against EnvConfig's fields (`utils.config.changes_of`); task name, num_envs, device,
    seed and the action mode come from this config (see `env_config`)."""
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    """PPO / MAPPO hyper-parameters."""

    def __post_init__(self):
        if isinstance(self.learner, dict):
            self.learner = from_dict(LearnerConfig, self.learner, where="learner")
        if isinstance(self.env, dict):
            self.env = changes_of(EnvConfig, self.env, where="env")
        self.validate()

    def validate(self) -> None:
        """Raise ConfigError naming the first bad field (run on construction; again by the runner)."""
        check_choice("task", self.task, TASKS)
        check_choice("method", self.method, METHODS)
        for name in ("num_envs", "max_samples", "episode_window"):
            check_positive_int(name, getattr(self, name))
        require(
            is_integer(self.torch_threads) and self.torch_threads >= 0,
            f"torch_threads must be a non-negative integer, got {self.torch_threads!r}",
        )
        require(is_integer(self.seed) and self.seed >= 0, f"seed must be a non-negative integer, got {self.seed!r}")
        canonical_device(self.device)  # the name only: a run's config may name a GPU this machine lacks
        require(isinstance(self.run_dir, str), f"run_dir must be a path, got {self.run_dir!r}")
        require(isinstance(self.learner, LearnerConfig), f"learner must be a LearnerConfig, got {self.learner!r}")
        self.learner.validate()
        require(isinstance(self.env, dict), f"env must be a mapping of environment settings, got {self.env!r}")
        rollout = self.num_envs * self.learner.num_steps_per_env
        require(
            self.learner.num_mini_batches <= rollout,
            f"learner.num_mini_batches={self.learner.num_mini_batches} exceeds the rollout's num_envs * "
            f"num_steps_per_env = {self.num_envs} * {self.learner.num_steps_per_env} = {rollout} env-steps",
        )
        require(self.max_samples < 2**63, f"max_samples must be below 2**63, got {self.max_samples}")
        _build_env_config(self, device="cpu")  # the env settings, in full; whether the device exists is the env's check

    def resolved_run_dir(self) -> str:
        return self.run_dir or f"runs/{self.task}_{self.method}_seed{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)


# keys a stored config (a checkpoint's, a run's config.yaml) lacks because it predates them, with the value
# that run was trained with
STORED_CONFIG_DEFAULTS = {"learner": {"distribution": "gaussian"}}


def complete_stored_config(values: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint's stored config with the keys it predates filled in as that run was trained."""
    return merge(STORED_CONFIG_DEFAULTS, values)


# the env's action mode for each learning method
ENV_ACTION_MODE = {"ours": "ours", "mappo": "offsets", "ppo": "offsets"}
RUN_FIXED_ENV_FIELDS = ("num_envs", "device", "seed")


def stored_env_config(values: dict[str, Any], source: str) -> tuple[EnvConfig, dict[str, Any]]:
    """(the EnvConfig, the completed config dict) of a stored run config (a checkpoint's, an exported policy's),
    for the code that runs a policy and never trains (evaluate, MPC, play, sim-to-sim, export). The EnvConfig is
    the run's settings on the CPU (a stored run may name a GPU this machine lacks): whoever builds the env sets
    the device. A ConfigError names `source` and the key."""
    cfg = update_from_dict(TrainConfig(), complete_stored_config(values), source=source)
    return _build_env_config(cfg, device="cpu"), cfg.to_dict()


def env_config(cfg: TrainConfig) -> EnvConfig:
    """The environment's EnvConfig: cfg.env over what the run fixes (task, num_envs, device, seed, action mode)."""
    return _build_env_config(cfg, cfg.device)


def _build_env_config(cfg: TrainConfig, device: str) -> EnvConfig:
    settings = to_dict(cfg.env)
    for key in RUN_FIXED_ENV_FIELDS:
        if key in settings:
            raise ConfigError(f"env.{key} is set by the run; use --{key.replace('_', '-')} instead")
    task_name = settings.get("task", {}).get("name", cfg.task)
    if task_name != cfg.task:
        raise ConfigError(f"env.task.name={task_name!r} contradicts --task {cfg.task}")
    mode = ENV_ACTION_MODE[cfg.method]
    action_mode = settings.get("action", {}).get("mode", mode)
    if action_mode != mode:
        raise ConfigError(f"env.action.mode={action_mode!r} contradicts --method {cfg.method} (which needs {mode!r})")
    fixed = {
        "num_envs": cfg.num_envs,
        "device": device,
        "seed": cfg.seed,
        "task": {"name": cfg.task},
        "action": {"mode": mode},
    }
    try:
        return from_dict(EnvConfig, merge(fixed, settings))
    except ConfigError as e:
        raise ConfigError(f"bad environment settings: {e}") from None


def for_device(device: str) -> TrainConfig:
    """Defaults for a device: rsl_rl's 4096-world settings on CUDA, a small CPU-sized run otherwise."""
    canonical_device(device)
    if device.startswith("cuda"):
        # legged_gym anymal_c: 4096 worlds, 24 steps, 5 epochs x 4 mini-batches, [512, 256, 128] elu.
        return TrainConfig(
            device=device,
            num_envs=4096,
            max_samples=24 * 4096 * 1500,
            learner=LearnerConfig(),
        )
    # CPU: 128 worlds (env throughput on 2 cores grows up to ~128-256 worlds) and legged_gym's flat-terrain
    # network sizes; 75 iterations (230k samples) took 466 s of training on 2 partly shared cores, in which walk4's
    # failure rate fell from 0.8 % to 0 % of steps and the episode length rose 20 -> 774 (docs/LEARNER.md).
    return TrainConfig(
        device=device,
        num_envs=128,
        max_samples=24 * 128 * 75,
        learner=LearnerConfig(
            num_steps_per_env=24,
            num_mini_batches=4,
            actor_hidden_dims=[128, 64, 32],
            critic_hidden_dims=[128, 64, 32],
            save_interval=25,
        ),
    )


# ---------------------------------------------------------------------------------------------
# dict / YAML / key=value overrides


def update_from_dict(cfg: TrainConfig, values: dict[str, Any], source: str = "config") -> TrainConfig:
    """A validated copy of `cfg` with the nested mapping `values` merged in; errors name `source` and the key."""
    return apply_overrides(cfg, values, source=source)


def parse_overrides(overrides: list[str]) -> dict[str, Any]:
    """Turn ["learner.gamma=0.98", "num_envs=8", "env.randomization.enabled=false"] into a nested mapping.

    Values are parsed as YAML scalars/lists. A bare learner field name (gamma=0.98) is accepted too.
    """
    learner_fields = {f.name for f in dataclasses.fields(LearnerConfig)}
    top_fields = {f.name for f in dataclasses.fields(TrainConfig)}
    parsed = []
    for item in overrides:
        parts, value = parse_override(item)
        if len(parts) == 1 and parts[0] not in top_fields and parts[0] in learner_fields:
            parts = ["learner", parts[0]]
        if len(parts) == 1 and (parts[0] in ("learner", "env") or parts[0] not in top_fields):
            raise ConfigError(
                f"override {item!r}: unknown key {parts[0]!r}; allowed: "
                f"{', '.join(sorted(top_fields - {'learner', 'env'}))}, "
                f"learner.<field> ({', '.join(sorted(learner_fields))}) or env.<section>.<field>"
            )
        parsed.append((parts, value))
    return nest(parsed)


def config_to_yaml(cfg: TrainConfig) -> str:
    return yaml.safe_dump(cfg.to_dict(), sort_keys=False)
