"""Evaluate a policy the way the paper's Table 1 does.

    python -m warp_quad.evaluate --checkpoint CKPT [--episodes 300] [--device cuda:0] [--seed K]
                                 [--no-randomization] [--out FILE] [--batch-size B]
    python -m warp_quad.evaluate --policy zero --task walk4 ...        # a scripted baseline, no checkpoint
    python -m warp_quad.evaluate --policy mpc --task walk2 [--mpc samples=512 --mpc horizon=25 ...]

Runs the policy deterministically (the mode of each head) in batched worlds, one episode per world
(all episodes at once on a GPU, in batches of --batch-size worlds on the CPU), and reports the mean
absolute deviation of the centre of mass from its target in x, y, z, the success rate (episodes that
reach the time limit without falling) with its 95% Wilson interval, the mean episode length and how
often each RMP was chosen. Writes the evaluation JSON (schema in warp_quad.eval.record) atomically and
prints a markdown row. `--policy mpc` is the sampling MPC baseline (docs/MPC.md): it needs no checkpoint,
plans on copies of the evaluated worlds, and its JSON also holds the planner's settings and cost.
"""

from __future__ import annotations

import argparse
import sys

from warp_quad.cli import command
from warp_quad.eval.engine import evaluate  # noqa: F401  (the library function, for callers of this module)
from warp_quad.eval.record import DETAIL_HEADER, detail_row
from warp_quad.eval.session import add_evaluate_arguments, evaluate_command
from warp_quad.learn.checkpoint import CheckpointError

PROG = "python -m warp_quad.evaluate"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=__doc__.split("\n\n")[2], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_evaluate_arguments(parser)
    return parser


@command(PROG, CheckpointError)
def main(argv=None) -> int:
    record, out = evaluate_command(build_parser().parse_args(argv))
    print(DETAIL_HEADER)
    print(detail_row(record))
    print(f"\nwritten {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
