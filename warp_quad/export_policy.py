"""Export a trained policy for deployment or another simulator.

    python -m warp_quad.export_policy --checkpoint CKPT --format onnx|torchscript --out FILE

Writes the deterministic actor (argmax of the RMP-choice head, mean of the joint-offset head) with its
observation normaliser inside, taking raw per-leg observations [B, 4, obs_dim] (ppo: the critic state
[B, state_dim]) and returning rmp_choice [B, 4] (ours only) and joint_offsets [B, 4, 3]. The input/output
layout, the action scale, PD gains, default pose and the training config are in the file's metadata
(docs/PLAY.md). ONNX needs the optional extra: pip install -e ".[export]".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from warp_quad.export.from_checkpoint import export_checkpoint, format_of
from warp_quad.export.writers import FORMATS, MissingExportDependency
from warp_quad.learn.checkpoint import CheckpointError
from warp_quad.learn.config import ConfigError

PROG = "python -m warp_quad.export_policy"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[2],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", metavar="CKPT", required=True, help="learner checkpoint (.pt)")
    parser.add_argument("--format", choices=FORMATS, help="output format (default: from the extension of --out)")
    parser.add_argument("--out", metavar="FILE", required=True, help="output file (.onnx, or .pt for TorchScript)")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        fmt = format_of(args.out, args.format)
        if Path(args.out).is_dir():
            raise ValueError(f"--out {args.out!r} is a directory, expected a file name")
        path = export_checkpoint(args.checkpoint, args.out, fmt)
    except (FileNotFoundError, CheckpointError, ConfigError, ValueError, MissingExportDependency) as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 2
    print(f"written {path} ({fmt})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
