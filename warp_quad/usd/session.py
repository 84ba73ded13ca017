"""What the export_usd command runs once its arguments are parsed: its flags (`add_export_arguments`), the checks of
the input, the output, the spacing and the size before any work, and the capture into a stage (`export`,
`export_command`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from warp_quad.env.config import TASKS
from warp_quad.eval.rollout import SCRIPTED_POLICIES, Policy, policy_from_args
from warp_quad.learn.output_paths import check_input, check_output
from warp_quad.sizes import check_usd_size
from warp_quad.usd.capture import capture_stage, check_spacing
from warp_quad.usd.stage import FORMATS
from warp_quad.utils.cli_args import (
    add_device_argument,
    add_output_argument,
    add_overwrite_flag,
    add_seed_argument,
    default_device,
    finite_float,
    positive_float,
    positive_int,
)
from warp_quad.utils.devices import check_device
from warp_quad.utils.file_kinds import POLICY_INPUTS, USD_STAGE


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


def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    """The export_usd command's flags."""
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


def export_command(args: argparse.Namespace) -> Path:
    """The export_usd command on its parsed flags (`add_export_arguments`); the stage written."""
    check_input(
        args.checkpoint, "--checkpoint", POLICY_INPUTS, "a training checkpoint or an exported TorchScript policy"
    )
    device = check_device(args.device or default_device())
    policy = policy_from_args(args.checkpoint, args.policy, args.task, device, args.seed)
    return export(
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
