"""The quadruped environment of a training run: TrainConfig -> EnvConfig -> QuadrupedEnv.

The learner core (runner, MAPPO, storage) works with any env that follows the protocol in docs/LEARNER.md; this
module is the one place that builds the quadruped env from a TrainConfig, for train, evaluate, export_usd and bench.
"""

from __future__ import annotations

import warp as wp

from warp_quad.env.config import ConfigError, EnvConfig, from_dict, merge
from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.learn.config import TrainConfig

ENV_ACTION_MODE = {"ours": "ours", "mappo": "offsets", "ppo": "offsets"}


def env_config(cfg: TrainConfig):
    """The environment's EnvConfig: cfg.env merged over what the run fixes (task, scale, device, seed, action mode)."""
    settings = cfg.env
    for key in ("num_envs", "device", "seed"):
        if key in settings:
            raise ConfigError(f"env.{key} is set by the run; use --{key.replace('_', '-')} instead")
    task_settings = settings.get("task", {})
    if not isinstance(task_settings, dict):
        raise ConfigError(f"env.task must be a mapping of task settings, got {task_settings!r}")
    if task_settings.get("name", cfg.task) != cfg.task:
        raise ConfigError(f"env.task.name={task_settings['name']!r} contradicts --task {cfg.task}")
    mode = ENV_ACTION_MODE[cfg.method]
    action_settings = settings.get("action", {})
    if isinstance(action_settings, dict) and action_settings.get("mode", mode) != mode:
        raise ConfigError(f"env.action.mode={action_settings['mode']!r} contradicts --method {cfg.method} (which needs {mode!r})")
    fixed = {"num_envs": cfg.num_envs, "device": cfg.device, "seed": cfg.seed, "task": {"name": cfg.task}, "action": {"mode": mode}}
    try:
        return from_dict(EnvConfig, merge(fixed, settings))
    except ConfigError as e:
        raise ConfigError(f"bad environment settings: {e}") from None
    except TypeError as e:
        raise ConfigError(f"bad environment settings {settings!r}: {e}") from None


def make_env(cfg: TrainConfig):
    """The quadruped environment of a training config: what train, evaluate, export and bench all build."""
    wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)  # no per-module load lines on the console
    return QuadrupedEnv(env_config(cfg))
