"""The batched quadruped environment: N Newton worlds of ANYmal C, stepped by Warp kernels, seen by torch without
copies. `QuadrupedEnv` is the entry point; `config` holds its dataclasses, `robot` the asset and index maps,
`tasks` walk4/3/2/1, `actions` the offsets / RMP action layers."""

from warp_quad.env.config import ActionConfig, ConfigError, EnvConfig, RandomizationConfig, SimConfig, TaskConfig
from warp_quad.env.quadruped import QuadrupedEnv

__all__ = ["ActionConfig", "ConfigError", "EnvConfig", "QuadrupedEnv", "RandomizationConfig", "SimConfig", "TaskConfig"]
