"""Watch a policy walk: roll it out and render a video with MuJoCo's offscreen renderer.

    python -m warp_quad.play --checkpoint CKPT [--seconds 10] [--video out.mp4] [--envs 4] [--fps 30]
    python -m warp_quad.play --policy zero|random --task walk2 --video asset.gif
    python -m warp_quad.play --checkpoint CKPT --engine mujoco --episodes 8      # sim-to-sim check

Renders the robot from assets/anymal_c.xml with a camera that follows the trunk: the centre-of-mass
target is a yellow sphere, each foot has a red (on the ground) or green (in the air) marker, and legs the
task penalises for touching the ground are purple; several worlds (--envs) are tiled into a grid.
--engine mujoco runs the policy in plain MuJoCo (C, CPU) on the same MJCF with our PD law and action layer
on the host, and prints the Table 1 metrics of the same --episodes episodes in both engines (docs/PLAY.md).
An existing --video or --out is replaced only with --overwrite.
MuJoCo renders with OSMesa on a CPU machine (apt-get install libosmesa6), with EGL where an NVIDIA GPU is
present; MUJOCO_GL overrides the choice.
"""

from __future__ import annotations

from warp_quad.render.gl_backend import select_gl_backend

select_gl_backend()  # before anything imports mujoco

import argparse  # noqa: E402
import sys  # noqa: E402

from warp_quad.cli import (  # noqa: E402
    add_device_argument,
    add_output_argument,
    add_overwrite_flag,
    add_seed_argument,
    check_input,
    check_output,
    command,
)
from warp_quad.env.config import TASKS  # noqa: E402
from warp_quad.eval.rollout import SCRIPTED_POLICIES, policy_from_args  # noqa: E402
from warp_quad.learn.checkpoint import CheckpointError  # noqa: E402
from warp_quad.playback.mujoco_play import default_output  # noqa: E402
from warp_quad.playback.session import ENGINES, check_engine_flags, check_renderer, play, video_settings  # noqa: E402
from warp_quad.render.video_writer import VIDEO_FORMATS, MissingVideoDependency, check_video_path  # noqa: E402
from warp_quad.sizes import check_evaluate_size, check_play_size  # noqa: E402
from warp_quad.utils.cli_args import default_device, positive_float, positive_int  # noqa: E402
from warp_quad.utils.file_kinds import POLICY_INPUTS, SIM2SIM_JSON, VIDEO  # noqa: E402

PROG = "python -m warp_quad.play"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=__doc__.split("\n\n")[2], formatter_class=argparse.RawDescriptionHelpFormatter
    )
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
    add_device_argument(parser, "cpu or cuda:N for the newton engine (default: cuda:0 if available, else cpu)")
    add_seed_argument(parser)
    parser.add_argument("--no-randomization", action="store_true", help="switch domain randomisation off")
    add_overwrite_flag(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    return parser


@command(PROG, CheckpointError, MissingVideoDependency)
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    device = "cpu" if args.engine == "mujoco" else (args.device or default_device())
    check_engine_flags(args.engine, out=args.out, episode_seconds=args.episode_seconds)
    check_input(
        args.checkpoint, "--checkpoint", POLICY_INPUTS, "a training checkpoint or an exported TorchScript policy"
    )
    policy = policy_from_args(args.checkpoint, args.policy, args.task, device, args.seed)
    video, fps, gif = video_settings(policy, args.engine, args.video, args.fps)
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
    summary, written = play(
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
    print(summary)
    print(f"written {', '.join(str(path) for path in written)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
