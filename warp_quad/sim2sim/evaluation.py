"""Table 1 metrics of a policy in the MuJoCo engine, first episode of each world, as evaluate computes them."""

from __future__ import annotations

import numpy as np

from warp_quad.env.config import EnvConfig
from warp_quad.eval.engine import rollout_first_episodes
from warp_quad.eval.metrics import summarize_episodes
from warp_quad.eval.record import build_record
from warp_quad.sim2sim.engine import MujocoQuadruped
from warp_quad.utils.config import apply_overrides

# randomisation terms the MuJoCo engine draws per episode; the others change model parameters (see engine.py)
EPISODE_TERMS = ("init_position", "init_yaw", "gains", "joint_bias")
MODEL_TERMS = ("friction", "mass", "com_height")


def shared_randomization(env_config: EnvConfig, randomize: bool) -> EnvConfig:
    """The env config with only the randomisation both engines apply, so that their metrics compare."""
    settings = {"randomization": {"enabled": bool(randomize), **{term: False for term in MODEL_TERMS}}}
    return apply_overrides(env_config, settings, source="sim-to-sim randomisation")


def mujoco_engine(policy, *, episodes: int, seed: int, randomize: bool) -> MujocoQuadruped:
    cfg = apply_overrides(
        shared_randomization(policy.env_config, randomize),
        {"num_envs": int(episodes), "device": "cpu", "seed": int(seed)},
        source="sim-to-sim check",
    )
    return MujocoQuadruped(cfg, episodes)


def rollout_mujoco(
    engine: MujocoQuadruped, act, *, initial=None, keep_qpos: bool = False, record_choice: bool = False, on_step=None
) -> dict[str, np.ndarray]:
    """Step until every world's first episode ended (eval.engine's rollout loop, checking every step: an ended
    MuJoCo world stands still); per-step records [T, K, ...], with the COM targets, foot contacts and failed legs,
    and the qpos [T + 1, K, nq] when kept."""
    snapshots = {"qpos": lambda: np.stack([d.qpos.copy() for d in engine.datas])} if keep_qpos else None
    return rollout_first_episodes(
        engine,
        act,
        record_choice,
        on_step,
        initial=initial,
        keep=("com_target", "foot_contact", "failed_legs"),
        snapshots=snapshots,
        extra_steps=1,
        check_every=1,
    )


def mujoco_record(policy, rollout: dict, engine: MujocoQuadruped, *, seed: int, randomize: bool) -> dict:
    record_choice = policy.records_choice
    summary = summarize_episodes(
        rollout["com_error"],
        rollout["terminated"],
        rollout["truncated"],
        rollout["rmp_choice"] if record_choice else None,
        leg_contact=rollout["leg_contact"],
        penalised_legs=tuple(engine.task.penalised_legs),
        thigh_contact=rollout.get("thigh_contact"),
    )
    terms = [t for t in EPISODE_TERMS if randomize and getattr(engine.cfg.randomization, t)]
    return build_record(
        summary,
        task=policy.task,
        method=policy.method,
        checkpoint=policy.checkpoint,
        seed=seed,
        device="cpu",
        randomization=randomize,
        control_dt=engine.control_dt,
        max_episode_length=engine.max_episode_length,
        extra={
            "engine": "mujoco",
            "mujoco_version": _mujoco_version(),
            "randomized_terms": terms,
            "train_samples": policy.samples,
            "train_seed": policy.train_seed,
            "episode_seconds": engine.max_episode_length * engine.control_dt,
        },
    )


def _mujoco_version() -> str:
    import mujoco

    return mujoco.__version__
