"""play on the Newton engine: the policy in its training environment, rendered to a video."""

from __future__ import annotations

from pathlib import Path

import torch

from warp_quad.eval.progress import StepProgress
from warp_quad.eval.rollout import Policy, make_eval_env
from warp_quad.playback.newton_capture import capture_newton
from warp_quad.playback.video import render_video
from warp_quad.render.scene import build_scene


def play_newton(
    policy: Policy,
    video: str | Path,
    *,
    device: str,
    seconds: float,
    envs: int,
    seed: int,
    randomize: bool,
    fps: float,
    width: int,
    height: int,
    progress: bool,
) -> dict:
    torch.manual_seed(seed)
    env = make_eval_env(policy, num_envs=envs, device=device, seed=seed, randomize=randomize)
    scene = build_scene(env.cfg.asset, width, height)
    steps = max(1, int(round(seconds / env.control_dt)))
    with StepProgress(steps, "simulate", enabled=progress) as bar:
        trajectory = capture_newton(env, policy.make_act(env), steps, scene, on_step=bar.step)
    frames = len(trajectory.frame_states(fps))
    with StepProgress(frames, "render", enabled=progress, unit="frame") as bar:
        render_video(trajectory, scene, video, fps=fps, width=width, height=height, on_frame=bar.step)
    return {"frames": frames, "steps": steps, "resets": int(trajectory.reset[1:].sum()), "trajectory": trajectory}
