"""Memory a command's sizes take (worlds, control steps, episodes, frames), estimated from its arguments and
configs before anything is built, and refused with the estimate when it cannot fit (warp_quad.utils.memory)."""

from __future__ import annotations

import math
import os

from warp_quad.env.config import EnvConfig
from warp_quad.learn.distributed import launched_by_torchrun, rank_device
from warp_quad.utils.memory import check_fits

# One world of the env: 146,320-146,717 bytes of GPU memory (docs/PERFORMANCE.md) and ~143 kB of host memory
# (warp_quad.mpc.config), rounded up. A CUDA env is built on the host first.
BYTES_PER_WORLD = 160_000
# torch's peak per world and rollout step over a training iteration (the rollout's storage and the update's
# activations): 1,160,557,568 bytes at 4,096 worlds x 24 steps on an H100 (results/gpu_h100_2026-12-21), rounded up
BYTES_PER_ENV_STEP = 12_288
RECORD_BYTES_PER_STEP = 22  # evaluate's records per world and step: COM error, done flags, RMP choices, contacts
CAPTURE_BYTES_PER_STEP = 19 * 4 + 17 + 19 * 8 * 2  # play: joint coordinates, targets, contacts; MuJoCo qpos copies
USD_BYTES_PER_STEP = 13 * 7 * 4 * 3 + 17 * 256  # export_usd: body poses (device, host, copy) and USD time samples
EXTRA_STEPS = 4  # evaluate's steps past the time limit


def _both(device: str, device_bytes: float, host_bytes: float) -> dict[str, int]:
    """Bytes per memory: a CUDA device's own plus the host's, or both on the host for the CPU."""
    if device.startswith("cuda"):
        return {device: int(device_bytes), "cpu": int(host_bytes)}
    return {"cpu": int(device_bytes + host_bytes)}


def control_steps(env: EnvConfig, seconds: float | None = None) -> tuple[float, int]:
    """(control dt, control steps of ``seconds``, default the task's episode) of an env config, unbuilt."""
    dt = env.sim.dt * env.sim.decimation
    seconds = env.task.episode_seconds if seconds is None else seconds
    return dt, max(1, math.ceil(seconds / dt))


def train_bytes(cfg) -> dict[str, int]:
    """A training run's memory; `cfg` is the train command's run config (its device, worlds and rollout length)."""
    device = cfg.env.device
    device = rank_device(device, int(os.environ.get("LOCAL_RANK", 0))) if launched_by_torchrun() else device
    worlds = cfg.env.num_envs
    per_world = BYTES_PER_WORLD + cfg.learner.num_steps_per_env * BYTES_PER_ENV_STEP
    return _both(device, worlds * per_world, worlds * BYTES_PER_WORLD if device.startswith("cuda") else 0)


def check_train_size(cfg) -> None:
    check_fits(f"--num-envs {cfg.env.num_envs}", train_bytes(cfg), "lower --num-envs (or learner.num_steps_per_env)")


def evaluate_bytes(
    env_config: EnvConfig, *, episodes: int, batch_size: int, device: str, episode_seconds: float | None = None
) -> dict[str, int]:
    _dt, steps = control_steps(env_config, episode_seconds)
    horizon = steps + EXTRA_STEPS
    batch = min(batch_size, episodes)
    on_device = batch * (BYTES_PER_WORLD + horizon * RECORD_BYTES_PER_STEP)
    return _both(device, on_device, 2 * episodes * horizon * RECORD_BYTES_PER_STEP)


def check_evaluate_size(
    env_config: EnvConfig, *, episodes: int, batch_size: int, device: str, episode_seconds: float | None = None
) -> None:
    need = evaluate_bytes(
        env_config, episodes=episodes, batch_size=batch_size, device=device, episode_seconds=episode_seconds
    )
    seconds = "" if episode_seconds is None else f", --episode-seconds {episode_seconds:g}"
    check_fits(
        f"--episodes {episodes} (batches of {min(batch_size, episodes)} worlds{seconds})",
        need,
        "lower --episodes, --batch-size or --episode-seconds",
    )


def play_bytes(
    env_config: EnvConfig, *, seconds: float, envs: int, device: str, fps: float, width: int, height: int, gif: bool
) -> dict[str, int]:
    _dt, steps = control_steps(env_config, seconds)
    frames = math.ceil(seconds * fps) + 1
    video = (2 * frames if gif else 2) * width * height * 3  # a GIF is encoded from all its frames at once
    return _both(device, envs * BYTES_PER_WORLD + (steps + 1) * envs * CAPTURE_BYTES_PER_STEP, video)


def check_play_size(
    env_config: EnvConfig, *, seconds: float, envs: int, device: str, fps: float, width: int, height: int, gif: bool
) -> None:
    need = play_bytes(
        env_config, seconds=seconds, envs=envs, device=device, fps=fps, width=width, height=height, gif=gif
    )
    check_fits(
        f"--seconds {seconds:g} with --envs {envs} at {width}x{height}, {fps:g} fps",
        need,
        "lower --seconds, --envs, --fps or the frame size (or write .mp4, which is not held in memory)",
    )


def usd_bytes(env_config: EnvConfig, *, seconds: float, envs: int, device: str) -> dict[str, int]:
    _dt, steps = control_steps(env_config, seconds)
    return _both(device, envs * BYTES_PER_WORLD, steps * envs * USD_BYTES_PER_STEP)


def check_usd_size(env_config: EnvConfig, *, seconds: float, envs: int, device: str) -> None:
    check_fits(
        f"--seconds {seconds:g} with --envs {envs}",
        usd_bytes(env_config, seconds=seconds, envs=envs, device=device),
        "lower --seconds or --envs",
    )
