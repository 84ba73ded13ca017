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
from pathlib import Path  # noqa: E402

from warp_quad.cli import add_overwrite_flag, check_input, check_output, command  # noqa: E402
from warp_quad.eval.rollout import SCRIPTED_POLICIES, policy_from_args  # noqa: E402
from warp_quad.learn.checkpoint import CheckpointError  # noqa: E402
from warp_quad.learn.config import TASKS  # noqa: E402
from warp_quad.render.gl_backend import renderer_unavailable_reason  # noqa: E402
from warp_quad.render.video_writer import VIDEO_FORMATS, MissingVideoDependency, check_video_path  # noqa: E402
from warp_quad.sizes import check_evaluate_size, check_play_size  # noqa: E402
from warp_quad.utils.cli_args import default_device, nonnegative_int, positive_float, positive_int  # noqa: E402
from warp_quad.utils.file_kinds import POLICY_INPUTS, SIM2SIM_JSON, VIDEO  # noqa: E402

PROG = "python -m warp_quad.play"
ENGINES = ("newton", "mujoco")
MP4_FPS, GIF_FPS = 30.0, 25.0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[2],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", metavar="CKPT", help="learner checkpoint (.pt) or exported TorchScript policy")
    source.add_argument("--policy", choices=SCRIPTED_POLICIES, help="scripted policy, for looking at the asset")
    parser.add_argument("--task", choices=TASKS, help="task of a scripted --policy (a checkpoint brings its own)")
    parser.add_argument("--engine", choices=ENGINES, default="newton",
                        help="newton (the training simulator, default) or mujoco (plain MuJoCo C on the CPU)")
    parser.add_argument("--video", metavar="FILE", help="output .mp4 or .gif (newton engine default: "
                                                        "play_<task>_<method>.mp4; mujoco engine: none unless given)")
    parser.add_argument("--seconds", type=positive_float, default=10.0, help="length of the video (default 10 s)")
    parser.add_argument("--envs", type=positive_int, default=1, help="worlds side by side in a grid (default 1)")
    parser.add_argument("--fps", type=positive_float,
                        help="video frame rate (default 30 for MP4, 25 for GIF, whose frame times are in 1/100 s)")
    parser.add_argument("--width", type=positive_int, default=640, help="video width in pixels (default 640)")
    parser.add_argument("--height", type=positive_int, default=480, help="video height in pixels (default 480)")
    parser.add_argument("--episodes", type=positive_int, default=8,
                        help="--engine mujoco: episodes for the Table 1 metrics (default 8)")
    parser.add_argument("--episode-seconds", type=positive_float,
                        help="--engine mujoco: override the task's time limit (smoke tests only)")
    parser.add_argument("--out", metavar="FILE", help="--engine mujoco: JSON of both engines' evaluation records "
                                                      "(default <run>/eval/<ckpt>_sim2sim_seed<K>.json)")
    parser.add_argument("--device", help="cpu or cuda:N for the newton engine (default: cuda:0 if available, else cpu)")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="seed (default 0)")
    parser.add_argument("--no-randomization", action="store_true", help="switch domain randomisation off")
    add_overwrite_flag(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    return parser


@command(PROG, CheckpointError, MissingVideoDependency)
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    device = "cpu" if args.engine == "mujoco" else (args.device or default_device())
    mujoco_only = [flag for flag, value in (("--out", args.out), ("--episode-seconds", args.episode_seconds))
                   if value is not None]
    if args.engine == "newton" and mujoco_only:
        raise ValueError(f"{', '.join(mujoco_only)} belong to --engine mujoco (the sim-to-sim check)")
    check_input(args.checkpoint, "--checkpoint", POLICY_INPUTS, "a training checkpoint or an exported TorchScript policy")
    policy = policy_from_args(args.checkpoint, args.policy, args.task, device, args.seed)
    video = args.video
    if video is None and args.engine == "newton":
        video = f"play_{policy.train_config.task}_{policy.method}.mp4"
    gif = video is not None and Path(video).suffix.lower() == ".gif"
    fps = args.fps or (GIF_FPS if gif else MP4_FPS)
    out = None
    if args.engine == "mujoco":
        from warp_quad.playback.mujoco_play import default_output

        out = check_output(args.out if args.out is not None else default_output(policy, args.seed), "--out",
                           writes=SIM2SIM_JSON, suffixes=(".json",), overwrite=args.overwrite, inputs=[args.checkpoint])
    if video is not None:  # bad output arguments fail here, before any simulation
        check_output(video, "--video", writes=VIDEO, suffixes=VIDEO_FORMATS, overwrite=args.overwrite,
                     inputs=[args.checkpoint, out])
        check_video_path(video, args.width, args.height)
        check_play_size(policy.train_config, seconds=args.seconds, envs=args.envs, device=device, fps=fps,
                        width=args.width, height=args.height, gif=gif)
        reason = renderer_unavailable_reason()
        if reason is not None:
            raise ValueError(reason)
    if args.engine == "newton":
        from warp_quad.playback.newton_play import play_newton

        result = play_newton(policy, video, device=device, seconds=args.seconds, envs=args.envs, seed=args.seed,
                             randomize=not args.no_randomization, fps=fps, width=args.width,
                             height=args.height, progress=not args.no_progress)
        print(f"{policy.train_config.task}/{policy.method}: {result['steps']} control steps in {args.envs} "
              f"world(s), {result['resets']} episode reset(s), {result['frames']} frames at {fps:g} fps")
        written = [Path(video)]
    else:
        from warp_quad.evaluate import evaluate
        from warp_quad.playback.mujoco_play import play_mujoco

        check_evaluate_size(policy.train_config, episodes=2 * args.episodes, batch_size=2 * args.episodes,
                            device=device, episode_seconds=args.episode_seconds)  # both engines hold every episode
        result = play_mujoco(policy, evaluate, episodes=args.episodes, seed=args.seed,
                             randomize=not args.no_randomization, device=device, out=out, video=video,
                             envs=args.envs, seconds=args.seconds, fps=fps, width=args.width,
                             height=args.height, episode_seconds=args.episode_seconds,
                             progress=not args.no_progress)
        print(result["table"])
        written = result["written"]
    print(f"written {', '.join(str(path) for path in written)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
