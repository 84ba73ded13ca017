"""What the play command runs once its arguments are parsed: its flags (`add_play_arguments`), the defaults they
leave open, the checks of inputs, outputs, sizes and flag combinations before any work, and the run of either engine
with its summary (`play_command`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from warp_quad.env.config import TASKS
from warp_quad.eval.rollout import SCRIPTED_POLICIES, Policy, policy_from_args
from warp_quad.eval.session import add_failure_arguments, failure_from_args, failure_suffix
from warp_quad.learn.output_paths import check_input, check_output
from warp_quad.playback.mujoco_play import default_output
from warp_quad.render.gl_backend import renderer_unavailable_reason
from warp_quad.render.video_writer import VIDEO_FORMATS, check_video_path
from warp_quad.sizes import check_evaluate_size, check_play_size
from warp_quad.utils.cli_args import (
    add_device_argument,
    add_output_argument,
    add_overwrite_flag,
    add_seed_argument,
    default_device,
    positive_float,
    positive_int,
)
from warp_quad.utils.file_kinds import POLICY_INPUTS, SIM2SIM_JSON, VIDEO

ENGINES = ("newton", "mujoco")
MP4_FPS, GIF_FPS = 30.0, 25.0


def add_play_arguments(parser: argparse.ArgumentParser) -> None:
    """The play command's flags."""
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", metavar="CKPT", help="learner checkpoint (.pt) or exported TorchScript policy")
    source.add_argument("--policy", choices=SCRIPTED_POLICIES, help="scripted policy, for looking at the asset")
    parser.add_argument("--task", choices=TASKS, help="task of a scripted --policy (a checkpoint brings its own)")
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default="newton",
        help="newton (the training simulator, default) or mujoco (plain MuJoCo C on the CPU)",
    )
    add_output_argument(
        parser,
        "output .mp4 or .gif (newton engine default: play_<task>_<method>.mp4; mujoco engine: none unless given)",
        flag="--video",
        metavar="FILE",
    )
    parser.add_argument("--seconds", type=positive_float, default=10.0, help="length of the video (default 10 s)")
    parser.add_argument("--envs", type=positive_int, default=1, help="worlds side by side in a grid (default 1)")
    parser.add_argument(
        "--fps",
        type=positive_float,
        help="video frame rate (default 30 for MP4, 25 for GIF, whose frame times are in 1/100 s)",
    )
    parser.add_argument("--width", type=positive_int, default=640, help="video width in pixels (default 640)")
    parser.add_argument("--height", type=positive_int, default=480, help="video height in pixels (default 480)")
    parser.add_argument(
        "--episodes", type=positive_int, default=8, help="--engine mujoco: episodes for the Table 1 metrics (default 8)"
    )
    parser.add_argument(
        "--episode-seconds",
        type=positive_float,
        help="--engine mujoco: override the task's time limit (smoke tests only)",
    )
    add_output_argument(
        parser,
        "--engine mujoco: JSON of both engines' evaluation records (default <run>/eval/<ckpt>_sim2sim_seed<K>.json)",
        metavar="FILE",
    )
    add_failure_arguments(parser, "play")
    add_device_argument(parser, "cpu or cuda:N for the newton engine (default: cuda:0 if available, else cpu)")
    add_seed_argument(parser)
    parser.add_argument("--no-randomization", action="store_true", help="switch domain randomisation off")
    add_overwrite_flag(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def play_command(args: argparse.Namespace) -> tuple[str, list[Path]]:
    """The play command on its parsed flags (`add_play_arguments`): every check before any work, then `play`;
    (what to print, the files written)."""
    device = "cpu" if args.engine == "mujoco" else (args.device or default_device())
    check_engine_flags(args.engine, out=args.out, episode_seconds=args.episode_seconds)
    check_input(
        args.checkpoint, "--checkpoint", POLICY_INPUTS, "a training checkpoint or an exported TorchScript policy"
    )
    policy = failure_from_args(policy_from_args(args.checkpoint, args.policy, args.task, device, args.seed), args)
    video, fps, gif = video_settings(policy, args.engine, args.video, args.fps, failure_suffix(args))
    out = None
    if args.engine == "mujoco":  # both engines hold every episode
        out = check_output(
            args.out if args.out is not None else default_output(policy, args.seed),
            "--out",
            writes=SIM2SIM_JSON,
            suffixes=(".json",),
            overwrite=args.overwrite,
            inputs=[args.checkpoint],
        )
    if video is not None:  # bad output arguments fail here, before any simulation
        check_output(
            video,
            "--video",
            writes=VIDEO,
            suffixes=VIDEO_FORMATS,
            overwrite=args.overwrite,
            inputs=[args.checkpoint, out],
        )
        check_video_path(video, args.width, args.height)
        check_play_size(
            policy.env_config,
            seconds=args.seconds,
            envs=args.envs,
            device=device,
            fps=fps,
            width=args.width,
            height=args.height,
            gif=gif,
        )
        check_renderer()
    if args.engine == "mujoco":
        check_evaluate_size(
            policy.env_config,
            episodes=2 * args.episodes,
            batch_size=2 * args.episodes,
            device=device,
            episode_seconds=args.episode_seconds,
        )
    return play(
        policy,
        args.engine,
        video,
        out,
        device=device,
        seconds=args.seconds,
        envs=args.envs,
        episodes=args.episodes,
        seed=args.seed,
        randomize=not args.no_randomization,
        fps=fps,
        width=args.width,
        height=args.height,
        episode_seconds=args.episode_seconds,
        progress=not args.no_progress,
    )


def check_engine_flags(engine: str, *, out, episode_seconds) -> None:
    """--out and --episode-seconds belong to the sim-to-sim check."""
    given = (("--out", out), ("--episode-seconds", episode_seconds))
    mujoco_only = [flag for flag, value in given if value is not None]
    if engine == "newton" and mujoco_only:
        raise ValueError(f"{', '.join(mujoco_only)} belong to --engine mujoco (the sim-to-sim check)")


def video_settings(
    policy: Policy, engine: str, video: str | None, fps: float | None, suffix: str = ""
) -> tuple[str | None, float, bool]:
    """(video path, frame rate, whether it is a GIF): the newton engine's default play_<task>_<method><suffix>.mp4,
    none for mujoco unless given; 30 fps for MP4, 25 for GIF (whose frame times are in 1/100 s)."""
    if video is None and engine == "newton":
        video = f"play_{policy.task}_{policy.method}{suffix}.mp4"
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
