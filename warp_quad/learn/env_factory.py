"""The quadruped environment of a training run: TrainConfig.env, checked on this machine (`learn.config.env_config`)
-> QuadrupedEnv.

The learner core (runner, MAPPO, storage) works with any env that follows the protocol in docs/LEARNER.md; this
module is the one place that builds the quadruped env from a TrainConfig, for train and bench. Code that never
trains (evaluate, MPC, play, sim-to-sim, export) builds an EnvConfig (`learn.config.stored_env_config` of a
checkpoint's stored config) and the env from it.
"""

from __future__ import annotations

from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.learn.config import TrainConfig, env_config


def make_env(cfg: TrainConfig, world_offset: int = 0, device: str | None = None) -> QuadrupedEnv:
    """The quadruped environment of a training config: what train and bench build.

    `world_offset` is added to the global index of the env's first world: the ranks of a data-parallel run pass
    rank * num_envs, so together they simulate worlds 0..R*num_envs-1 with the randomisation of one env of all
    those worlds (it is keyed by global world index), and no two ranks the same worlds. `device` replaces the
    run's (a rank's own GPU).
    """
    return QuadrupedEnv(env_config(cfg, device=device, world_offset=cfg.env.world_offset + world_offset))
