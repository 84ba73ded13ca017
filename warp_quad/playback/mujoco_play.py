"""play --engine mujoco: the sim-to-sim check. The same episodes in plain MuJoCo and in Newton, side by side."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from warp_quad.eval.engine import evaluate
from warp_quad.eval.progress import StepProgress
from warp_quad.eval.record import DETAIL_HEADER, detail_row
from warp_quad.eval.rollout import Policy, make_eval_env
from warp_quad.playback.trajectory import Trajectory
from warp_quad.playback.video import render_video
from warp_quad.render.scene import build_scene
from warp_quad.sim2sim.evaluation import mujoco_engine, mujoco_record, rollout_mujoco, shared_randomization
from warp_quad.sim2sim.initial_states import newton_initial_states
from warp_quad.utils.atomic_io import write_json_atomic
from warp_quad.utils.config import apply_overrides

SCHEMA = "warp_quad.sim2sim/1"


def default_output(policy: Policy, seed: int) -> Path:
    """<run>/eval/<checkpoint>_sim2sim_seed<K>.json next to a run's checkpoints/.

    Else ./sim2sim_<task>_<method>_seed<K>.json."""
    if policy.checkpoint is not None:
        checkpoint = Path(policy.checkpoint)
        run_dir = checkpoint.parent.parent if checkpoint.parent.name == "checkpoints" else checkpoint.parent
        return run_dir / "eval" / f"{checkpoint.stem}_sim2sim_seed{seed}.json"
    return Path(f"sim2sim_{policy.task}_{policy.method}_seed{seed}.json")


def with_episode_seconds(policy: Policy, seconds: float | None) -> Policy:
    """The policy with a shorter time limit (smoke tests only: Table 1 uses the task's own)."""
    if seconds is None:
        return policy
    config = apply_overrides(
        policy.env_config, {"task": {"episode_seconds": float(seconds)}}, source="--episode-seconds"
    )
    return dataclasses.replace(policy, env_config=config)


def mujoco_trajectory(rollout: dict, engine, worlds: int, steps: int) -> Trajectory:
    """States 0..steps of the first ``worlds`` episodes of a kept MuJoCo rollout (an ended episode stands still)."""
    steps = min(steps, rollout["qpos"].shape[0] - 1)
    com_target = np.concatenate([rollout["com_target"][:1], rollout["com_target"]])[: steps + 1, :worlds]
    contact = np.concatenate([np.zeros_like(rollout["foot_contact"][:1]), rollout["foot_contact"]])[
        : steps + 1, :worlds
    ]
    reset = np.zeros(contact.shape[:2], dtype=bool)
    reset[0] = True
    failed = np.concatenate([np.zeros_like(rollout["failed_legs"][:1]), rollout["failed_legs"]])[: steps + 1, :worlds]
    return Trajectory(
        qpos=rollout["qpos"][: steps + 1, :worlds],
        com_target=com_target,
        foot_contact=contact > 0.5,
        reset=reset,
        control_dt=engine.control_dt,
        penalised_legs=tuple(engine.task.penalised_legs),
        failed_legs=failed > 0.5 if engine.task.failure_mode != "none" else None,
    )


def engine_table(records: dict[str, dict]) -> str:
    """DETAIL_HEADER with an engine column in front, one row per engine."""
    header, rule = DETAIL_HEADER.split("\n")
    rows = [f"| {engine} {detail_row(record)}" for engine, record in records.items()]
    return "\n".join([f"| engine {header}", f"|---{rule}", *rows])


def play_mujoco(
    policy: Policy,
    *,
    episodes: int,
    seed: int,
    randomize: bool,
    device: str,
    out: str | Path,
    video: str | Path | None,
    envs: int,
    seconds: float,
    fps: float,
    width: int,
    height: int,
    episode_seconds: float | None = None,
    progress: bool = True,
) -> dict:
    """Run both engines on the same episodes (the Newton side through eval.engine.evaluate); write the JSON of both
    records (and a video of the MuJoCo run)."""
    policy = with_episode_seconds(policy, episode_seconds)
    out = Path(out)
    torch.manual_seed(seed)
    newton_policy = dataclasses.replace(policy, env_config=shared_randomization(policy.env_config, randomize))
    # the Newton env's own reset draws start the MuJoCo episodes: same poses, targets, gains and joint errors
    initial = newton_initial_states(
        make_eval_env(newton_policy, num_envs=episodes, device=device, seed=seed, randomize=randomize)
    )
    engine = mujoco_engine(policy, episodes=episodes, seed=seed, randomize=randomize)
    with StepProgress(engine.max_episode_length + 1, f"mujoco {policy.task}/{policy.method}", enabled=progress) as bar:
        rollout = rollout_mujoco(
            engine,
            policy.make_act(engine),
            initial=initial,
            keep_qpos=video is not None,
            record_choice=policy.records_choice,
            on_step=bar.step,
        )
    mujoco = mujoco_record(policy, rollout, engine, seed=seed, randomize=randomize)
    newton = evaluate(
        newton_policy, episodes=episodes, device=device, seed=seed, randomize=randomize, progress=progress
    )
    newton["extra"]["engine"] = "newton"
    records = {"newton": newton, "mujoco": mujoco}
    write_json_atomic(out, {"schema": SCHEMA, **records})
    written = [out]
    if video is not None:
        steps = max(1, int(round(seconds / engine.control_dt)))
        trajectory = mujoco_trajectory(rollout, engine, min(envs, episodes), steps)
        scene = build_scene(engine.cfg.asset, width, height)
        with StepProgress(len(trajectory.frame_states(fps)), "render", enabled=progress, unit="frame") as bar:
            render_video(trajectory, scene, video, fps=fps, width=width, height=height, on_frame=bar.step)
        written.append(Path(video))
    return {"records": records, "written": written, "table": engine_table(records)}
