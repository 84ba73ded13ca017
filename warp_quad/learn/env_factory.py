"""The quadruped environment of a training run: TrainConfig -> EnvConfig (`learn.config.env_config`) -> QuadrupedEnv.

The learner core (runner, MAPPO, storage) works with any env that follows the protocol in docs/LEARNER.md; this
module is the one place that builds the quadruped env from a TrainConfig, for train, evaluate, export_usd and bench.
"""

from __future__ import annotations

from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.learn.config import TrainConfig, env_config


def make_env(cfg: TrainConfig) -> QuadrupedEnv:
    """The quadruped environment of a training config: what train, evaluate, export and bench all build."""
    return QuadrupedEnv(env_config(cfg))
