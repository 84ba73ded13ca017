"""Table 1 and Figure 4 of the paper from our runs.

    python -m warp_quad.report --runs DIR [DIR ...] --out DIR [--group-by method|run] [--overwrite]

Searches every --runs directory recursively for

- evaluation JSONs (schema ``warp_quad.evaluation/1`` or ``/2``, see warp_quad.eval.record), -> OUT/table1.md, and
  those made under a leg failure (``evaluate --failure``, the failure tasks) -> OUT/failures.md instead
- training runs: a directory with ``metrics.csv`` (columns ``samples`` and ``mean_episode_length``)
  and ``config.yaml`` (``task``, ``method``, ``seed``), -> OUT/figure4.png and OUT/figure4.svg (episode length vs
  samples) and, when the CSVs have ``wall_time`` and ``success_fraction``, OUT/figure4_wall.png / .svg (training-time
  success vs wall-clock time); runs that log the exploration noise also -> OUT/learning.png / .svg (noise, training
  vs deterministic-evaluation success, episode length; warp_quad.eval.learning) and, those with evaluation curves
  (``eval/curve_seed*.json``, tools/eval_curve.py), OUT/curves.md (samples to 95 % success and tracking, the best and
  the final checkpoint).

``--group-by run`` compares variants of one method (a study: std bound on / off, RMP choice overrides): rows and
curves are then named after the run directory, without its task prefix and ``_seed<k>`` suffix
(``walk2_ours_choice-random_seed0`` -> ``ours_choice-random``), so seeds of one variant still pool.

Several evaluations of one task and method (different training or evaluation seeds) are pooled: COM deviations are
averaged over the runs, successes are summed and their Wilson interval is taken over all pooled episodes.
Several training seeds are drawn as their mean with a band of +-1 standard deviation; at each sample
count only the seeds that reached it are averaged. Cells whose evaluations differ from the paper's protocol (a
changed episode length, fewer than 300 episodes, randomisation off) are marked, and a note under Table 1 lists
them. The files are written together (none if the command fails or is stopped); existing ones only with --overwrite.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from warp_quad.cli import add_output_argument, add_overwrite_flag, check_input, check_output_dir, command
from warp_quad.eval.report import GROUPINGS, REPORT_FILES, report_outputs, write_outputs
from warp_quad.utils.file_kinds import EVALUATION_JSON

PROG = "python -m warp_quad.report"


def write_report(roots, out_dir: str | Path, group_by: str = "method", overwrite: bool = False) -> list[Path]:
    """Write table1.md and the figures (figure4, figure4_wall, learning) for whatever the roots hold; return the paths.

    Every output is checked before any input is read; all are written together at the end (atomic_path each).
    """
    roots = [Path(r) for r in roots]
    for root in roots:
        if not root.exists():
            raise FileNotFoundError(f"--runs {root}: no such file or directory")
        if root.is_file():
            check_input(root, "--runs", (EVALUATION_JSON,), "run directories or evaluation JSONs")
    out_dir = check_output_dir(out_dir, "--out", REPORT_FILES, overwrite=overwrite)
    return write_outputs(out_dir, report_outputs(roots, group_by))


@command(PROG)
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", nargs="+", required=True, help="directories (or JSON files) to search")
    add_output_argument(parser, "output directory", required=True)
    parser.add_argument(
        "--group-by",
        choices=GROUPINGS,
        default="method",
        help="method (Table 1) or run: name rows and curves after the run directories (studies)",
    )
    add_overwrite_flag(parser)
    args = parser.parse_args(argv)
    written = write_report(args.runs, args.out, group_by=args.group_by, overwrite=args.overwrite)
    for path in written:
        print(path)
    print(f"written {len(written)} file(s) to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
