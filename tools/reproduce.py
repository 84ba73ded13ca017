"""Evaluate every committed policy again with another evaluation seed and say whether its success reproduces.

    python tools/reproduce.py results/gpu_<card>_<date> [--seed 1] [--device cuda:0] [--out DIR]

For each run folder under the results tree that holds `policy.pt` and the queue's evaluation `eval/final_seed0.json`,
this runs `python -m warp_quad.evaluate` on that policy with the same episodes, task and randomisation but
evaluation seed --seed (fresh worlds, other randomised parameters), into DIR/<group>/<run>_seed<S>.json (DIR:
<results>/reproduce, outside the run folders, so `report --runs <results>/table1` keeps one evaluation per run).
Evaluations already there are kept. It then writes DIR/reproduce.md: both successes with their Wilson intervals
and a two-sided two-proportion z-test; a policy reproduces when p >= 0.05. Exit status 1 when one does not.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

ORIGINAL = Path("eval") / "final_seed0.json"
ALPHA = 0.05


def originals(results: Path) -> list[tuple[Path, dict]]:
    """(run folder, original evaluation record) of every run with a policy and its final evaluation."""
    found = []
    for record_path in sorted(results.rglob(str(ORIGINAL))):
        run = record_path.parent.parent
        if (run / "policy.pt").exists():
            found.append((run, json.loads(record_path.read_text())))
    return found


def evaluate_command(run: Path, record: dict, seed: int, device: str, out: Path, extra: list[str]) -> list[str]:
    command = [sys.executable, "-m", "warp_quad.evaluate", "--checkpoint", str(run / "policy.pt")]
    command += ["--episodes", str(record["episodes"]), "--seed", str(seed), "--device", device, "--out", str(out)]
    if not record["randomization"]:
        command.append("--no-randomization")
    return command + ["--no-progress", *extra]


def two_proportion_p(successes_a: int, n_a: int, successes_b: int, n_b: int) -> float:
    """Two-sided p-value of the pooled two-proportion z-test (1.0 when both rates are 0 or both are 1)."""
    pooled = (successes_a + successes_b) / (n_a + n_b)
    variance = pooled * (1.0 - pooled) * (1.0 / n_a + 1.0 / n_b)
    if variance == 0.0:
        return 1.0
    z = (successes_a / n_a - successes_b / n_b) / math.sqrt(variance)
    return math.erfc(abs(z) / math.sqrt(2.0))


def comparison_row(name: str, original: dict, again: dict) -> tuple[str, bool]:
    """One markdown row and whether the success reproduces."""
    a, b = original["success"], again["success"]
    p = two_proportion_p(a["count"], original["episodes"], b["count"], again["episodes"])

    def text(record: dict) -> str:
        low, high = record["success"]["ci95"]
        return f"{100 * record['success']['rate']:.1f}% [{100 * low:.1f}, {100 * high:.1f}] (n={record['episodes']})"

    difference = 100 * (b["rate"] - a["rate"])
    reproduces = p >= ALPHA
    cells = [name, original["task"], original["method"], f"{original['seed']} / {again['seed']}", text(original)]
    cells += [text(again), f"{difference:+.1f}", f"{p:.3f}", "yes" if reproduces else "**no**"]
    return "| " + " | ".join(cells) + " |", reproduces


HEADER = (
    "| run | task | method | evaluation seeds | success (first) | success (again) | difference [points] | p "
    "| reproduces |\n"
    "|---|---|---|---|---|---|---|---|---|"
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--device", default="cuda:0")
    parser.add_argument("--out", type=Path, default=None, help="default: <results>/reproduce")
    parser.add_argument("--episode-seconds", type=float, default=None, help="smoke tests only")
    args = parser.parse_args(argv)
    if not args.results.is_dir():
        parser.error(f"{args.results}: not a folder")
    runs = originals(args.results)
    if not runs:
        parser.error(f"{args.results}: no run folder with policy.pt and {ORIGINAL}")
    if any(record["seed"] == args.seed for _, record in runs):
        parser.error(f"--seed {args.seed}: the first evaluations used it; pick another")
    out = args.out or args.results / "reproduce"
    extra = [] if args.episode_seconds is None else ["--episode-seconds", str(args.episode_seconds)]
    rows, failed = [HEADER], []
    for run, record in runs:
        name = str(run.relative_to(args.results))
        target = out / run.parent.relative_to(args.results) / f"{run.name}_seed{args.seed}.json"
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            print(f"evaluate {name} with seed {args.seed}", flush=True)
            done = subprocess.run(evaluate_command(run, record, args.seed, args.device, target, extra), cwd=ROOT)
            if done.returncode != 0 or not target.exists():
                print(f"{name}: evaluation failed (exit status {done.returncode})", file=sys.stderr)
                failed.append(name)
                continue
        row, reproduces = comparison_row(name, record, json.loads(target.read_text()))
        rows.append(row)
        if not reproduces:
            failed.append(name)
    (out / "reproduce.md").write_text(
        f"# Committed policies evaluated again (evaluation seed {args.seed})\n\n"
        f"`python tools/reproduce.py {args.results} --seed {args.seed} --device {args.device}`. A policy reproduces "
        f"when the two-sided two-proportion z-test of its two successes gives p >= {ALPHA}.\n\n"
        + "\n".join(rows)
        + "\n"
    )
    print("\n".join(rows))
    print(f"wrote {out / 'reproduce.md'}" + (f"; not reproduced: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
