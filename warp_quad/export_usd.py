"""Capture a gait as an OpenUSD stage.

    python -m warp_quad.export_usd --checkpoint CKPT [--device D] [--seconds 10] [--envs K] [--out gait.usda]
    python -m warp_quad.export_usd --policy zero|random --task walk2 [--envs 3] [--out asset.usdc]

Rolls the policy out (deterministic: the mode of each head) in K worlds and writes a stage with one
Xform per body per robot (time-sampled translate + orient, one time code per control step), the
asset's collision shapes as UsdGeom Capsule / Cube / Sphere, the centre-of-mass target as a yellow
sphere and a contact marker on each foot, red while it touches the ground and green while it does
not. In the failure tasks a failed leg's shapes turn cyan from the step it fails, with a time-sampled
warp_quad:failed:<leg> flag on its robot. Robots stand side by side along y (--spacing).
.usda / .usdc / .usdz by the extension of --out.
Nothing is written unless the whole capture succeeds; an existing --out is replaced only with --overwrite.
"""

from __future__ import annotations

import argparse
import sys

from warp_quad.cli import command
from warp_quad.learn.checkpoint import CheckpointError
from warp_quad.usd.session import add_export_arguments, export, export_command  # noqa: F401  (export: for callers)
from warp_quad.usd.stage import stage_summary

PROG = "python -m warp_quad.export_usd"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=__doc__.split("\n\n")[2], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_export_arguments(parser)
    return parser


@command(PROG, CheckpointError)
def main(argv=None) -> int:
    path = export_command(build_parser().parse_args(argv))
    print(stage_summary(path))
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
