"""Learner and training-run configuration: dataclasses with defaults, validated on construction.

A run's config has three sections, each setting in one of them: `env` (the environment's EnvConfig: task, world
count, device, seed, physics, randomisation), `learner` (LearnerConfig: PPO / MAPPO hyper-parameters) and `run`
(RunConfig: method, samples, run directory, logging). Defaults follow rsl_rl / legged_gym's ANYmal C PPO settings
for 4096 worlds on a GPU and a scaled-down variant for the 2-core CPU, both applied by `for_device`. A run's
resolved config is written to `<run_dir>/config.yaml` and can be passed back with `--config` to repeat the run.
Dicts, YAML and `key=value` overrides go through the one config mechanism (`warp_quad.utils.config`) that the env's
configs use too; config.yaml files and checkpoints of the flat layout that came before the sections load through
`complete_stored_config`, and its key spellings (num_envs=8, max_samples=2e6) still work as overrides.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import yaml

from warp_quad.env.config import EnvConfig, default_asset_path
from warp_quad.utils.config import (
    ConfigError,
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
    entropy_coef_continuous: float = 0.0
    """Entropy bonus weight of the continuous head. 0 by default: with the tanh head a bonus holds the std near the
    squashed entropy's maximum, so the noise stops shrinking (legged_gym's 0.01 is for its plain Gaussian). walk2
    tracked its target far more often with it (one seed each): its presets (configs/walk2_*.yaml) and campaign runs
    use 0.01; docs/LEARNER.md, "The continuous entropy bonus", has the GPU runs behind both choices."""
    entropy_decay_samples: float = 0.0
    """Training samples over which the continuous entropy bonus falls linearly from entropy_coef_continuous to 0,
    then stays 0 (0: a constant bonus). Early exploration with a noise that still shrinks once the task is learnt."""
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
    graph_update: bool = True
    """CUDA, one process: capture one PPO mini-batch step as a CUDA graph and replay it for every mini-batch
    (learn/graphed_update.py); the eager step is launch-bound on large cards (0.20 -> 0.095 s per 8,192-world
    update, docs/PERFORMANCE.md). Ignored on the CPU and with several ranks; false runs the eager step."""
    graph_act: bool = True
    """CUDA, one process: capture the rollout's policy step (normalisers, actor, critic, sampling, the storage's
    writes) as a CUDA graph and replay it every control step (learn/graphed_act.py; 0.70 -> 0.42 ms a control step
    at 4,096 worlds on an H200, docs/PERFORMANCE.md). Ignored on the CPU and with several ranks; false acts eagerly."""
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
        for name in ("value_loss_coef", "entropy_coef_continuous", "entropy_coef_discrete", "entropy_decay_samples"):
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
            "graph_update",
            "graph_act",
        ):
            require(
                isinstance(getattr(self, name), bool),
                f"learner.{name} must be true or false, got {getattr(self, name)!r}",
            )


@dataclass
class RunConfig:
    """What a training run learns with, how long, and where its results go (the env and learner have their own
    sections: the task, world count, device and seed are `env` settings)."""

    method: str = "ours"
    """"ours" (4 agents, RMP choice + joint offsets), "mappo" (4 agents, joint offsets only),
    "ppo" (1 agent on the global state, 12 joint offsets, team reward). It fixes env.action.mode
    (ENV_ACTION_MODE)."""
    max_samples: int = 230_400
    """Environment samples (world control steps, summed over worlds) to train for."""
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

    def __post_init__(self):
        check_choice("run.method", self.method, METHODS)
        for name in ("max_samples", "episode_window"):
            check_positive_int(f"run.{name}", getattr(self, name))
        require(self.max_samples < 2**63, f"run.max_samples must be below 2**63, got {self.max_samples}")
        require(
            is_integer(self.torch_threads) and self.torch_threads >= 0,
            f"run.torch_threads must be a non-negative integer, got {self.torch_threads!r}",
        )
        require(isinstance(self.run_dir, str), f"run.run_dir must be a path, got {self.run_dir!r}")
        require(isinstance(self.progress, bool), f"run.progress must be true or false, got {self.progress!r}")


# the env's action mode for each learning method
ENV_ACTION_MODE = {"ours": "ours", "mappo": "offsets", "ppo": "offsets"}
SECTIONS = ("env", "learner", "run")


@dataclass
class TrainConfig:
    """One training run: the environment (EnvConfig: task, world count, device, seed, physics, ...), the learner's
    hyper-parameters and the run (method, length, output). Each section may be given as its dataclass or as a
    mapping of its fields; an env mapping changes EnvConfig's defaults, and its action mode follows run.method."""

    env: EnvConfig = field(default_factory=dict)
    """The environment's settings (`env_section`; `env_config(cfg)` is the EnvConfig checked on this machine)."""
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    """PPO / MAPPO hyper-parameters."""
    run: RunConfig = field(default_factory=RunConfig)
    """Method, samples to train for, run directory, logging."""

    def __post_init__(self):
        if isinstance(self.run, dict):
            self.run = from_dict(RunConfig, self.run, where="run")
        if isinstance(self.learner, dict):
            self.learner = from_dict(LearnerConfig, self.learner, where="learner")
        if isinstance(self.env, dict):
            require(isinstance(self.run, RunConfig), f"run must be a RunConfig, got {self.run!r}")
            self.env = env_section(self.env, self.run.method)
        self.validate()

    def validate(self) -> None:
        """Raise ConfigError naming the first bad field (run on construction; again by the runner)."""
        require(isinstance(self.run, RunConfig), f"run must be a RunConfig, got {self.run!r}")
        require(isinstance(self.learner, LearnerConfig), f"learner must be a LearnerConfig, got {self.learner!r}")
        require(isinstance(self.env, EnvConfig), f"env must be an EnvConfig, got {self.env!r}")
        self.learner.validate()
        mode = ENV_ACTION_MODE[self.run.method]
        require(
            self.env.action.mode == mode,
            f"env.action.mode={self.env.action.mode!r} contradicts --method {self.run.method} (which needs {mode!r})",
        )
        rollout = self.env.num_envs * self.learner.num_steps_per_env
        require(
            self.learner.num_mini_batches <= rollout,
            f"learner.num_mini_batches={self.learner.num_mini_batches} exceeds the rollout's env.num_envs * "
            f"num_steps_per_env = {self.env.num_envs} * {self.learner.num_steps_per_env} = {rollout} env-steps",
        )

    def resolved_run_dir(self) -> str:
        return self.run.run_dir or f"runs/{self.env.task.name}_{self.run.method}_seed{self.env.seed}"

    def to_dict(self) -> dict[str, Any]:
        """The sectioned mapping config.yaml and checkpoints store; the packaged asset is stored as "" (EnvConfig's
        default), so the file names no path of the machine that wrote it."""
        values = to_dict(self)
        if values["env"]["asset"] == str(default_asset_path()):
            values["env"]["asset"] = ""
        return values

    def override_base(self, update: dict) -> dict:
        """The mapping `update_from_dict` merges `update` onto: a new task name drops the old task's defaults
        (TaskConfig.override_base), and a method given without an action mode takes its own."""
        base = self.to_dict()
        env_update = update.get("env") if isinstance(update.get("env"), dict) else {}
        task_update = env_update.get("task")
        if isinstance(task_update, dict):
            base["env"]["task"] = self.env.task.override_base(task_update)
        method_given = isinstance(update.get("run"), dict) and "method" in update["run"]
        action_update = env_update.get("action") if isinstance(env_update.get("action"), dict) else {}
        if method_given and "mode" not in action_update:
            del base["env"]["action"]["mode"]
        return base


def env_section(values: dict | None, method: str) -> EnvConfig:
    """The EnvConfig of a run's env settings (a mapping of EnvConfig fields over its defaults), with the action
    mode of `method`; a contradicting env.action.mode is an error.

    EnvConfig checks that its device exists, but a run's config may name a GPU this machine lacks (a stored run, a
    preset for another machine): the section is built on the CPU and keeps the device's name, checked for its
    format here and on the machine by `env_config`."""
    settings = changes_of(EnvConfig, values, where="env")
    mode = ENV_ACTION_MODE[method]
    action_mode = settings.get("action", {}).get("mode", mode)
    if action_mode != mode:
        raise ConfigError(f"env.action.mode={action_mode!r} contradicts --method {method} (which needs {mode!r})")
    device = settings.get("device", "cpu")
    canonical_device(device)
    try:
        env = from_dict(EnvConfig, merge(settings, {"device": "cpu", "action": {"mode": mode}}))
    except ConfigError as e:
        raise ConfigError(f"bad environment settings: {e}") from None
    env.device = device
    return env


def env_config(cfg: TrainConfig, device: str | None = None, world_offset: int | None = None) -> EnvConfig:
    """The run's EnvConfig, checked on this machine (its device exists), as a new object; `device` and
    `world_offset` replace the run's (a rank's own GPU and worlds under torchrun)."""
    values = to_dict(cfg.env)
    values["device"] = cfg.env.device if device is None else device
    if world_offset is not None:
        values["world_offset"] = world_offset
    return from_dict(EnvConfig, values)


# where each key of the flat layout (a run config before the env / learner / run sections: config.yaml files and
# checkpoints written until 2026-12-17, and `num_envs=8`-style overrides) lives now
FLAT_LAYOUT_KEYS = {
    "task": ("env", "task", "name"),
    "num_envs": ("env", "num_envs"),
    "device": ("env", "device"),
    "seed": ("env", "seed"),
    "method": ("run", "method"),
    "max_samples": ("run", "max_samples"),
    "run_dir": ("run", "run_dir"),
    "progress": ("run", "progress"),
    "episode_window": ("run", "episode_window"),
    "torch_threads": ("run", "torch_threads"),
}


def sectioned(values: dict[str, Any]) -> dict[str, Any]:
    """A run config mapping in the sectioned layout: each key of the flat layout moved to its section (the flat
    layout's `env` mapping held changes to EnvConfig, as the env section does, and its `learner` is the learner
    section). A value given both ways must agree."""
    require(isinstance(values, dict), f"expected a mapping of config keys, got {values!r}")
    out = {key: value for key, value in values.items() if key not in FLAT_LAYOUT_KEYS}
    for key, path in FLAT_LAYOUT_KEYS.items():
        if key not in values:
            continue
        given = lookup(out, path)
        require(
            given is MISSING or given == values[key],
            f"{key}={values[key]!r} and {'.'.join(path)}={given!r} disagree (the flat layout's {key} is "
            f"{'.'.join(path)})",
        )
        out = merge(out, nest([(list(path), values[key])]))
    return out


# a task's own learner settings, where no config file, flag or override sets them (launch.resolve_config): walk2
# tracked its moving target in 97 % of the evaluated episodes at 100M samples with the continuous entropy bonus and
# in 46 % without (docs/LEARNER.md, "The continuous entropy bonus"; configs/walk2_*.yaml set it too)
TASK_LEARNER_DEFAULTS: dict[str, dict[str, Any]] = {"walk2": {"entropy_coef_continuous": 0.01}}


MISSING = object()


def lookup(values: dict, path: tuple[str, ...]):
    """The value at `path` in a nested mapping, or MISSING."""
    for part in path:
        if not isinstance(values, dict) or part not in values:
            return MISSING
        values = values[part]
    return values


# keys a stored config (a checkpoint's, a run's config.yaml) lacks because it predates them, with the value
# that run was trained with
STORED_CONFIG_DEFAULTS = {"learner": {"distribution": "gaussian"}}


def complete_stored_config(values: dict[str, Any]) -> dict[str, Any]:
    """A stored run config (a checkpoint's, an exported policy's, a config.yaml) in the sectioned layout, with the
    keys it predates filled in as that run was trained: the one converter every reader of a stored config uses."""
    return merge(STORED_CONFIG_DEFAULTS, sectioned(values))


def stored_env_config(values: dict[str, Any], source: str) -> tuple[EnvConfig, dict[str, Any]]:
    """(the EnvConfig, the completed config dict) of a stored run config (a checkpoint's, an exported policy's),
    for the code that runs a policy and never trains (evaluate, MPC, play, sim-to-sim, export). The EnvConfig is
    the run's settings on the CPU (a stored run may name a GPU this machine lacks): whoever builds the env sets
    the device. A ConfigError names `source` and the key."""
    cfg = update_from_dict(TrainConfig(), complete_stored_config(values), source=source)
    return env_config(cfg, device="cpu"), cfg.to_dict()


def for_device(device: str) -> TrainConfig:
    """The one place of the per-device defaults: rsl_rl's 4096-world settings on CUDA, a small CPU-sized run
    otherwise (the world count, samples and network sizes; everything else is the sections' defaults)."""
    canonical_device(device)
    if device.startswith("cuda"):
        # legged_gym anymal_c: 4096 worlds, 24 steps, 5 epochs x 4 mini-batches, [512, 256, 128] elu.
        return TrainConfig(
            env={"device": device, "num_envs": 4096},
            learner=LearnerConfig(),
            run=RunConfig(max_samples=24 * 4096 * 1500),
        )
    # CPU: 128 worlds (env throughput on 2 cores grows up to ~128-256 worlds) and legged_gym's flat-terrain
    # network sizes; 75 iterations (230k samples) took 466 s of training on 2 partly shared cores, in which walk4's
    # failure rate fell from 0.8 % to 0 % of steps and the episode length rose 20 -> 774 (docs/LEARNER.md).
    return TrainConfig(
        env={"device": device, "num_envs": 128},
        learner=LearnerConfig(
            num_steps_per_env=24,
            num_mini_batches=4,
            actor_hidden_dims=[128, 64, 32],
            critic_hidden_dims=[128, 64, 32],
            save_interval=25,
        ),
        run=RunConfig(max_samples=24 * 128 * 75),
    )


# ---------------------------------------------------------------------------------------------
# dict / YAML / key=value overrides


def update_from_dict(cfg: TrainConfig, values: dict[str, Any], source: str = "config") -> TrainConfig:
    """A validated copy of `cfg` with the nested mapping `values` (sectioned or flat layout) merged in; errors name
    `source` and the key."""
    try:
        update = {key: value for key, value in sectioned(values).items() if value is not None}
        unknown = [key for key in update if key not in SECTIONS]
        if unknown:
            raise ConfigError(
                f"unknown key {unknown[0]!r} for TrainConfig; allowed: {', '.join(SECTIONS)} (or a key of the flat "
                f"layout: {', '.join(FLAT_LAYOUT_KEYS)})"
            )
        for key, value in update.items():
            require(isinstance(value, dict), f"{key} must be a mapping of its section's fields, got {value!r}")
        return TrainConfig(**merge(cfg.override_base(update), update))
    except ConfigError as err:
        if source:
            raise ConfigError(f"{source}: {err}") from None
        raise


def parse_overrides(overrides: list[str]) -> dict[str, Any]:
    """Turn ["learner.gamma=0.98", "env.num_envs=8", "run.max_samples=2e6", "env.randomization.enabled=false"] into
    a nested mapping in the sectioned layout.

    Values are parsed as YAML scalars/lists. A bare learner field name (gamma=0.98) and a key of the flat layout
    (num_envs=8, task=walk3, max_samples=2e6) are accepted too, and go to their section.
    """
    learner_fields = {f.name for f in dataclasses.fields(LearnerConfig)}
    parsed = []
    for item in overrides:
        parts, value = parse_override(item)
        if len(parts) == 1 and parts[0] in learner_fields:
            parts = ["learner", parts[0]]
        elif len(parts) == 1 and parts[0] in FLAT_LAYOUT_KEYS:
            parts = list(FLAT_LAYOUT_KEYS[parts[0]])
        if len(parts) == 1 or parts[0] not in SECTIONS:
            raise ConfigError(
                f"override {item!r}: unknown key {'.'.join(parts)!r}; allowed: env.<field> (env.num_envs, "
                f"env.seed, env.task.name, env.sim.dt, ...), run.<field> "
                f"({', '.join(f.name for f in dataclasses.fields(RunConfig))}), learner.<field> "
                f"({', '.join(sorted(learner_fields))}), a bare learner field, or a key of the flat layout "
                f"({', '.join(FLAT_LAYOUT_KEYS)})"
            )
        parsed.append((parts, value))
    return sectioned(nest(parsed))


def config_to_yaml(cfg: TrainConfig) -> str:
    return yaml.safe_dump(cfg.to_dict(), sort_keys=False)
