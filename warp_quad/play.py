"""Watch a policy walk: roll it out and render a video with MuJoCo's offscreen renderer.

    python -m warp_quad.play --checkpoint CKPT [--seconds 10] [--video out.mp4] [--envs 4] [--fps 30]
    python -m warp_quad.play --policy zero|random --task walk2 --video asset.gif
    python -m warp_quad.play --checkpoint CKPT --engine mujoco --episodes 8      # sim-to-sim check

Renders the robot from assets/anymal_c.xml with a camera that follows the trunk: the centre-of-mass
target is a yellow sphere, each foot has a red (on the ground) or green (in the air) marker, and legs the
task penalises for touching the ground are purple, a leg that has failed (the failure tasks) cyan from the moment
it fails; several worlds (--envs) are tiled into a grid.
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

from warp_quad.cli import command  # noqa: E402
from warp_quad.learn.checkpoint import CheckpointError  # noqa: E402
from warp_quad.playback.session import add_play_arguments, play_command  # noqa: E402
from warp_quad.render.video_writer import MissingVideoDependency  # noqa: E402

PROG = "python -m warp_quad.play"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=__doc__.split("\n\n")[2], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_play_arguments(parser)
    return parser


@command(PROG, CheckpointError, MissingVideoDependency)
def main(argv=None) -> int:
    summary, written = play_command(build_parser().parse_args(argv))
    print(summary)
    print(f"written {', '.join(str(path) for path in written)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
