"""What the play command runs once its arguments are checked: the defaults its flags leave open, the checks of
flag combinations, and the run of either engine with its summary."""

from __future__ import annotations

from pathlib import Path

from warp_quad.eval.rollout import Policy
from warp_quad.render.gl_backend import renderer_unavailable_reason

ENGINES = ("newton", "mujoco")
MP4_FPS, GIF_FPS = 30.0, 25.0


def check_engine_flags(engine: str, *, out, episode_seconds) -> None:
    """--out and --episode-seconds belong to the sim-to-sim check."""
    given = (("--out", out), ("--episode-seconds", episode_seconds))
    mujoco_only = [flag for flag, value in given if value is not None]
    if engine == "newton" and mujoco_only:
        raise ValueError(f"{', '.join(mujoco_only)} belong to --engine mujoco (the sim-to-sim check)")


def video_settings(policy: Policy, engine: str, video: str | None, fps: float | None) -> tuple[str | None, float, bool]:
    """(video path, frame rate, whether it is a GIF): the newton engine's default play_<task>_<method>.mp4, none for
    mujoco unless given; 30 fps for MP4, 25 for GIF (whose frame times are in 1/100 s)."""
    if video is None and engine == "newton":
        video = f"play_{policy.task}_{policy.method}.mp4"
    gif = video is not None and Path(video).suffix.lower() == ".gif"
    return video, fps or (GIF_FPS if gif else MP4_FPS), gif


def check_renderer() -> None:
    reason = renderer_unavailable_reason()
    if reason is not None:
        raise ValueError(reason)


def play(
    policy: Policy,
    engine: str,
    video: str | None,
    out: Path | None,
    *,
    device: str,
    seconds: float,
    envs: int,
    episodes: int,
    seed: int,
    randomize: bool,
    fps: float,
    width: int,
    height: int,
    episode_seconds: float | None,
    progress: bool,
) -> tuple[str, list[Path]]:
    """Run the policy on ``engine``; (what to print, the files written)."""
    if engine == "newton":
        from warp_quad.playback.newton_play import play_newton

        result = play_newton(
            policy,
            video,
            device=device,
            seconds=seconds,
            envs=envs,
            seed=seed,
            randomize=randomize,
            fps=fps,
            width=width,
            height=height,
            progress=progress,
        )
        return (
            f"{policy.task}/{policy.method}: {result['steps']} control steps in {envs} "
            f"world(s), {result['resets']} episode reset(s), {result['frames']} frames at {fps:g} fps",
            [Path(video)],
        )
    from warp_quad.playback.mujoco_play import play_mujoco

    result = play_mujoco(
        policy,
        episodes=episodes,
        seed=seed,
        randomize=randomize,
        device=device,
        out=out,
        video=video,
        envs=envs,
        seconds=seconds,
        fps=fps,
        width=width,
        height=height,
        episode_seconds=episode_seconds,
        progress=progress,
    )
    return result["table"], result["written"]
