"""Learner and training-run configuration: dataclasses with defaults, validation and overrides.

Defaults follow rsl_rl / legged_gym's ANYmal C PPO settings for 4096 worlds on a GPU
(`for_device("cuda:0")`) and a scaled-down variant for the 2-core CPU (`for_device("cpu")`).
A run's resolved config is written to `<run_dir>/config.yaml` and can be passed back with
`--config` to repeat the run.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import yaml

from warp_quad.env.config import TASKS, ConfigError
from warp_quad.env.config import merge as deep_merge

METHODS = ("ours", "mappo", "ppo")
SCHEDULES = ("adaptive", "fixed")
ACTIVATIONS = ("elu", "relu", "tanh", "selu", "lrelu")
AGENT_ID_MODES = ("auto", "always", "never")
REWARD_MODES = ("team", "agent")
STD_MODES = ("bounded", "free")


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
    init_noise_std: float = 1.0
    """Initial standard deviation of the Gaussian head (learned, state independent)."""
    std_mode: str = "bounded"
    """"bounded": the learned std is squashed into [min_std, max_std] (a sigmoid of the parameter, in log space);
    "free": rsl_rl's unbounded log-std (it ran away to std 188 under the entropy bonus at 4096 worlds)."""
    min_std: float = 0.05
    """Lower bound of the Gaussian head's std with std_mode=bounded."""
    max_std: float = 1.2
    """Upper bound of the Gaussian head's std with std_mode=bounded (just above init_noise_std)."""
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

    def validate(self) -> None:
        _check_positive_int(self, "num_steps_per_env", "num_learning_epochs", "num_mini_batches", "save_interval")
        _check_positive_float(
            self, "learning_rate", "desired_kl", "min_learning_rate", "max_learning_rate", "clip_param",
            "max_grad_norm", "init_noise_std", "observation_clip",
        )
        _check_nonnegative_float(self, "value_loss_coef", "entropy_coef_continuous", "entropy_coef_discrete")
        _check_choice(self, "schedule", SCHEDULES)
        _check_choice(self, "activation", ACTIVATIONS)
        _check_choice(self, "agent_id_input", AGENT_ID_MODES)
        _check_choice(self, "reward_mode", REWARD_MODES)
        _check_choice(self, "std_mode", STD_MODES)
        _check_positive_float(self, "min_std", "max_std")
        if self.std_mode == "bounded" and not self.min_std < self.init_noise_std < self.max_std:
            raise ConfigError(f"learner.std_mode=bounded needs min_std < init_noise_std < max_std, got "
                              f"{self.min_std} < {self.init_noise_std} < {self.max_std}")
        for name in ("gamma", "lam", "value_norm_beta"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not 0.0 <= value <= 1.0:
                raise ConfigError(f"learner.{name} must be a number in [0, 1], got {value!r}")
        if self.min_learning_rate > self.max_learning_rate:
            raise ConfigError(
                f"learner.min_learning_rate ({self.min_learning_rate}) exceeds max_learning_rate ({self.max_learning_rate})"
            )
        if not isinstance(self.num_choices, int) or isinstance(self.num_choices, bool) or self.num_choices < 2:
            raise ConfigError(f"learner.num_choices must be an integer >= 2, got {self.num_choices!r}")
        for name in ("actor_hidden_dims", "critic_hidden_dims"):
            dims = getattr(self, name)
            if (
                not isinstance(dims, (list, tuple))
                or len(dims) == 0
                or not all(isinstance(d, int) and not isinstance(d, bool) and d > 0 for d in dims)
            ):
                raise ConfigError(f"learner.{name} must be a non-empty list of positive integers, got {dims!r}")
        for name in ("use_clipped_value_loss", "normalize_advantages", "share_actor_parameters",
                     "normalize_observations", "normalize_values"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"learner.{name} must be true or false, got {getattr(self, name)!r}")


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
    """Episode statistics (length, return, success) are means over the last this many finished episodes (rsl_rl: 100)."""
    torch_threads: int = 1
    """torch CPU threads on device "cpu" (1 is fastest for these small networks, more so on shared cores;
    0 keeps torch's default)."""
    env: dict[str, Any] = field(default_factory=dict)
    """Environment settings merged into its config (e.g. {"sim": {"decimation": 11}, "randomization":
    {"enabled": False}}); task name, num_envs, device, seed and the action mode come from this config."""
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    """PPO / MAPPO hyper-parameters."""

    def validate(self) -> None:
        _check_choice(self, "task", TASKS, prefix="")
        _check_choice(self, "method", METHODS, prefix="")
        _check_positive_int(self, "num_envs", "max_samples", "episode_window", prefix="")
        if not isinstance(self.torch_threads, int) or isinstance(self.torch_threads, bool) or self.torch_threads < 0:
            raise ConfigError(f"torch_threads must be a non-negative integer, got {self.torch_threads!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ConfigError(f"seed must be a non-negative integer, got {self.seed!r}")
        check_device(self.device)
        if not isinstance(self.run_dir, str):
            raise ConfigError(f"run_dir must be a path, got {self.run_dir!r}")
        if not isinstance(self.env, dict):
            raise ConfigError(f"env must be a mapping of environment settings, got {self.env!r}")
        self.learner.validate()

    def resolved_run_dir(self) -> str:
        return self.run_dir or f"runs/{self.task}_{self.method}_seed{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def check_device(device: str) -> None:
    """Raise ConfigError unless `device` is "cpu", "cuda" or "cuda:N"."""
    ok = isinstance(device, str) and (
        device in ("cpu", "cuda") or (device.startswith("cuda:") and device[5:].isdigit())
    )
    if not ok:
        raise ConfigError(f"device must be 'cpu', 'cuda' or 'cuda:N', got {device!r}")


def for_device(device: str) -> TrainConfig:
    """Defaults for a device: rsl_rl's 4096-world settings on CUDA, a small CPU-sized run otherwise."""
    check_device(device)
    if device.startswith("cuda"):
        # legged_gym anymal_c: 4096 worlds, 24 steps, 5 epochs x 4 mini-batches, [512, 256, 128] elu.
        return TrainConfig(
            device=device,
            num_envs=4096,
            max_samples=24 * 4096 * 1500,
            learner=LearnerConfig(),
        )
    # CPU: 128 worlds (env throughput on 2 cores grows up to ~128-256 worlds) and legged_gym's flat-terrain
    # network sizes; 75 iterations (230k samples) took 6.5 minutes on 2 cores (10 when shared with other jobs),
    # in which walk4's failure rate fell from 1.0 % to 0.16 % of steps and the episode length rose 18 -> 500.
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


def _field_names(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def update_from_dict(cfg: TrainConfig, values: dict[str, Any], source: str = "config") -> TrainConfig:
    """Return a copy of `cfg` with the (nested) mapping `values` applied; unknown keys are errors."""
    if not isinstance(values, dict):
        raise ConfigError(f"{source}: expected a mapping of config keys, got {type(values).__name__}")
    cfg = dataclasses.replace(cfg, learner=dataclasses.replace(cfg.learner), env=dict(cfg.env))
    allowed = _field_names(TrainConfig)
    for key, value in values.items():
        if key not in allowed:
            raise ConfigError(f"{source}: unknown key {key!r}; allowed: {', '.join(allowed)}")
        if key == "learner":
            if not isinstance(value, dict):
                raise ConfigError(f"{source}: 'learner' must be a mapping, got {value!r}")
            learner_allowed = _field_names(LearnerConfig)
            for lkey, lvalue in value.items():
                if lkey not in learner_allowed:
                    raise ConfigError(
                        f"{source}: unknown key 'learner.{lkey}'; allowed: {', '.join(learner_allowed)}"
                    )
                setattr(cfg.learner, lkey, _coerce(getattr(cfg.learner, lkey), lvalue, f"learner.{lkey}", source))
        elif key == "env":
            if not isinstance(value, dict):
                raise ConfigError(f"{source}: 'env' must be a mapping, got {value!r}")
            cfg.env = deep_merge(cfg.env, value)
        else:
            setattr(cfg, key, _coerce(getattr(cfg, key), value, key, source))
    return cfg


def _coerce(current: Any, value: Any, name: str, source: str) -> Any:
    """Accept ints for float fields and tuples for lists; reject values of another type."""
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: {name} must be true or false, got {value!r}")
        return value
    if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(current, list) and isinstance(value, tuple):
        value = list(value)
    if type(value) is not type(current):
        raise ConfigError(f"{source}: {name} must be of type {type(current).__name__}, got {value!r}")
    return value


def parse_overrides(overrides: list[str]) -> dict[str, Any]:
    """Turn ["learner.gamma=0.98", "num_envs=8", "env.randomize=false"] into a nested mapping.

    Values are parsed as YAML scalars/lists. A bare learner field name (gamma=0.98) is accepted too.
    """
    learner_fields = set(_field_names(LearnerConfig))
    top_fields = set(_field_names(TrainConfig))
    nested: dict[str, Any] = {}
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like key=value (e.g. learner.gamma=0.98)")
        key, raw = item.split("=", 1)
        key = key.strip()
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError as e:
            raise ConfigError(f"override {item!r}: cannot parse value {raw!r}: {e}") from None
        parts = key.split(".")
        if len(parts) == 1 and parts[0] not in top_fields and parts[0] in learner_fields:
            parts = ["learner", parts[0]]
        if len(parts) == 1:
            if parts[0] in ("learner", "env") or parts[0] not in top_fields:
                raise ConfigError(
                    f"override {item!r}: unknown key {key!r}; allowed: {', '.join(sorted(top_fields - {'learner', 'env'}))}, "
                    f"learner.<field> ({', '.join(sorted(learner_fields))}) or env.<field>"
                )
            nested[parts[0]] = value
        elif len(parts) == 2 and parts[0] == "learner":
            nested.setdefault("learner", {})[parts[1]] = value
        elif len(parts) >= 2 and parts[0] == "env" and all(parts[1:]):
            node = nested.setdefault("env", {})
            for part in parts[1:-1]:
                node = node.setdefault(part, {})
                if not isinstance(node, dict):
                    raise ConfigError(f"override {item!r} conflicts with another override of {part!r}")
            node[parts[-1]] = value
        else:
            raise ConfigError(
                f"override {item!r}: unknown key {key!r}; use <field>, learner.<field> or env.<section>.<field>"
            )
    return nested


def config_to_yaml(cfg: TrainConfig) -> str:
    return yaml.safe_dump(cfg.to_dict(), sort_keys=False)


# ---------------------------------------------------------------------------------------------
# validation helpers (messages name the field and what is allowed)


def _check_positive_int(obj, *names: str, prefix: str = "learner.") -> None:
    for name in names:
        value = getattr(obj, name)
        if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
            raise ConfigError(f"{prefix}{name} must be a positive integer, got {value!r}")


def _check_positive_float(obj, *names: str, prefix: str = "learner.") -> None:
    for name in names:
        value = getattr(obj, name)
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not value > 0.0 or value != value:
            raise ConfigError(f"{prefix}{name} must be a positive number, got {value!r}")


def _check_nonnegative_float(obj, *names: str, prefix: str = "learner.") -> None:
    for name in names:
        value = getattr(obj, name)
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not value >= 0.0:
            raise ConfigError(f"{prefix}{name} must be a non-negative number, got {value!r}")


def _check_choice(obj, name: str, allowed: tuple[str, ...], prefix: str = "learner.") -> None:
    value = getattr(obj, name)
    if value not in allowed:
        raise ConfigError(f"{prefix}{name} must be one of {', '.join(allowed)}; got {value!r}")
