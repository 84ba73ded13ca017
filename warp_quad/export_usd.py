"""Capture a gait as an OpenUSD stage.

    python -m warp_quad.export_usd --checkpoint CKPT [--device D] [--seconds 10] [--envs K] [--out gait.usda]
    python -m warp_quad.export_usd --policy zero|random --task walk2 [--envs 3] [--out asset.usdc]

Rolls the policy out (deterministic: the mode of each head) in K worlds and writes a stage with one
Xform per body per robot (time-sampled translate + orient, one time code per control step), the
asset's collision shapes as UsdGeom Capsule / Cube / Sphere, the centre-of-mass target as a yellow
sphere and a contact marker on each foot, red while it touches the ground and green while it does
not. Robots stand side by side along y (--spacing). .usda / .usdc / .usdz by the extension of --out.
Nothing is written unless the whole capture succeeds; an existing --out is replaced only with --overwrite.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from warp_quad.cli import (
    add_device_argument,
    add_output_argument,
    add_overwrite_flag,
    add_seed_argument,
    check_input,
    check_output,
    command,
)
from warp_quad.env.config import TASKS
from warp_quad.eval.rollout import SCRIPTED_POLICIES, Policy, policy_from_args
from warp_quad.learn.checkpoint import CheckpointError
from warp_quad.sizes import check_usd_size
from warp_quad.usd.capture import capture_stage, check_spacing
from warp_quad.usd.stage import FORMATS, stage_summary
from warp_quad.utils.cli_args import default_device, finite_float, positive_float, positive_int
from warp_quad.utils.devices import check_device
from warp_quad.utils.file_kinds import POLICY_INPUTS, USD_STAGE

PROG = "python -m warp_quad.export_usd"


def export(
    policy: Policy,
    out: str | Path,
    *,
    device: str,
    seconds: float,
    envs: int,
    seed: int,
    randomize: bool,
    spacing: float,
    overwrite: bool = False,
) -> Path:
    """The checks before any work (output path, spacing, size), then usd.capture.capture_stage."""
    out = check_output(
        out,
        "--out",
        writes=USD_STAGE,
        suffixes=FORMATS,
        overwrite=overwrite,
        inputs=[policy.checkpoint] if policy is not None else [],
    )
    check_spacing(spacing)
    check_usd_size(policy.env_config, seconds=seconds, envs=envs, device=device)
    return capture_stage(
        policy, out, device=device, seconds=seconds, envs=envs, seed=seed, randomize=randomize, spacing=spacing
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=__doc__.split("\n\n")[2], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", metavar="CKPT", help="learner checkpoint (.pt) to roll out")
    source.add_argument("--policy", choices=SCRIPTED_POLICIES, help="scripted policy, for looking at the asset")
    parser.add_argument("--task", choices=TASKS, help="task (default: the checkpoint's, or walk4)")
    add_device_argument(parser)
    parser.add_argument("--seconds", type=positive_float, default=10.0, help="captured time (default 10 s)")
    parser.add_argument("--envs", type=positive_int, default=1, help="robots side by side (default 1)")
    parser.add_argument(
        "--spacing", type=finite_float, default=2.0, help="distance between robots along y [m] (default 2)"
    )
    add_seed_argument(parser)
    parser.add_argument("--no-randomization", action="store_true", help="switch domain randomisation off")
    add_output_argument(parser, "output .usda / .usdc / .usdz (default gait.usda)", default="gait.usda")
    add_overwrite_flag(parser)
    return parser


@command(PROG, CheckpointError)
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    check_input(
        args.checkpoint, "--checkpoint", POLICY_INPUTS, "a training checkpoint or an exported TorchScript policy"
    )
    device = check_device(args.device or default_device())
    policy = policy_from_args(args.checkpoint, args.policy, args.task, device, args.seed)
    path = export(
        policy,
        args.out,
        device=device,
        seconds=args.seconds,
        envs=args.envs,
        seed=args.seed,
        randomize=not args.no_randomization,
        spacing=args.spacing,
        overwrite=args.overwrite,
    )
    print(stage_summary(path))
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
