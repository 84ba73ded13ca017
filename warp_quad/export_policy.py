"""Export a trained policy for deployment or another simulator.

    python -m warp_quad.export_policy --checkpoint CKPT [--format onnx|torchscript] --out FILE [--overwrite]

Writes the deterministic actor (argmax of the RMP-choice head, mean of the joint-offset head) with its
observation normaliser inside, taking raw per-leg observations [B, 4, obs_dim] (ppo: the critic state
[B, state_dim]) and returning rmp_choice [B, 4] (ours only) and joint_offsets [B, 4, 3]. The input/output
layout, the action scale, PD gains, default pose and the training config are in the file's metadata
(docs/PLAY.md). The format is --out's suffix (.onnx; .pt, .ts or .torchscript), and --format, when given, must
agree with it. ONNX needs the optional extra: pip install -e ".[export]".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from warp_quad.cli import add_output_argument, add_overwrite_flag, check_input, check_output, command
from warp_quad.export.from_checkpoint import SUFFIX_FORMAT, export_checkpoint
from warp_quad.export.writers import FORMATS, MissingExportDependency
from warp_quad.learn.checkpoint import CheckpointError
from warp_quad.utils.file_kinds import EXPORTED_ONNX, EXPORTED_TORCHSCRIPT, POLICY_CHECKPOINT, TRAINING_CHECKPOINT

PROG = "python -m warp_quad.export_policy"
KINDS = {"torchscript": EXPORTED_TORCHSCRIPT, "onnx": EXPORTED_ONNX}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=__doc__.split("\n\n")[2], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--checkpoint", metavar="CKPT", required=True, help="learner checkpoint (.pt)")
    parser.add_argument("--format", choices=FORMATS, help="output format (default: from the extension of --out)")
    add_output_argument(
        parser, "output file (.onnx; .pt, .ts or .torchscript for TorchScript)", metavar="FILE", required=True
    )
    add_overwrite_flag(parser)
    return parser


def output_format(out: str, requested: str | None) -> str:
    """The format --out's suffix names; --format, when given, must agree with it."""
    suffix = Path(out).suffix.lower()
    named = SUFFIX_FORMAT.get(suffix)
    if requested is not None and named is not None and named != requested:
        raise ValueError(
            f"--format {requested} but --out {out!r} has the suffix of {named} ({suffix}); make them agree"
        )
    if named is None:
        allowed = " / ".join(s for s, f in SUFFIX_FORMAT.items() if requested in (None, f))
        told = "cannot tell the format from" if requested is None else f"--format {requested} is not written as"
        raise ValueError(f"--out {out!r}: {told} {suffix or 'a name without extension'!r}; use {allowed}")
    return named


@command(PROG, CheckpointError, MissingExportDependency)
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    check_input(
        args.checkpoint,
        "--checkpoint",
        (TRAINING_CHECKPOINT, POLICY_CHECKPOINT),
        "a training checkpoint (<run>/checkpoints/*.pt)",
    )
    fmt = output_format(args.out, args.format)
    out = check_output(args.out, "--out", writes=KINDS[fmt], overwrite=args.overwrite, inputs=[args.checkpoint])
    path = export_checkpoint(args.checkpoint, out, fmt)
    print(f"written {path} ({fmt})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
