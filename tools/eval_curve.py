"""Deterministic evaluation of every checkpoint of a run: the learning curve as a user's policy would score.

    python tools/eval_curve.py RUN_DIR [RUN_DIR ...] [--episodes 300] [--device cuda:0] [--seed 0] [--every K]

For each run, one evaluation env is built (from its first checkpoint, as `python -m warp_quad.evaluate` builds
it) and each `checkpoints/iter_*.pt` (every K-th, and always the last) is run for one episode per world
with the mode of each head. Writes RUN_DIR/eval/curve.json: per checkpoint the iteration, the training samples,
success (no fall within the task's time limit) with its Wilson interval, tracking success (success and a
mean planar COM deviation under TRACKING_TOLERANCE_M), the mean COM deviation and the mean episode length.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from warp_quad.eval.engine import rollout_first_episodes  # noqa: E402
from warp_quad.eval.metrics import TRACKING_TOLERANCE_M, summarize_episodes  # noqa: E402
from warp_quad.eval.rollout import load_policy, make_eval_env  # noqa: E402
from warp_quad.utils.atomic_io import write_json_atomic  # noqa: E402


def checkpoints(run_dir: Path, every: int) -> list[Path]:
    found = sorted((run_dir / "checkpoints").glob("iter_*.pt"), key=lambda p: int(re.findall(r"\d+", p.stem)[0]))
    return [p for i, p in enumerate(found) if i % every == every - 1 or i == len(found) - 1]


def score(batch: dict[str, np.ndarray]) -> dict:
    """The evaluation record's numbers (warp_quad.eval.metrics.summarize_episodes) of one checkpoint's rollout."""
    summary = summarize_episodes(batch["com_error"], batch["terminated"], batch["truncated"])
    n = summary.episodes
    return {
        "episodes": n,
        "success": summary.success_rate,
        "success_ci95": list(summary.success_ci95),
        "tracking_success": summary.tracking_successes / n,
        "tracking_success_ci95": list(summary.tracking_ci95),
        "planar_com_dev_m": summary.planar_com_dev_mean,
        "com_abs_dev_m": list(summary.com_abs_dev_mean),
        "mean_episode_length": summary.mean_episode_length,
    }


def evaluate_run(run_dir: Path, episodes: int, device: str, seed: int, every: int) -> dict:
    paths = checkpoints(run_dir, every)
    if not paths:
        raise FileNotFoundError(f"{run_dir}: no checkpoints/iter_*.pt")
    first = load_policy(paths[0], device)
    env = make_eval_env(first, num_envs=episodes, device=device, seed=seed, randomize=True)
    rows = []
    for path in paths:
        started = time.perf_counter()
        policy = load_policy(path, device)
        torch.manual_seed(seed)
        batch = rollout_first_episodes(env, policy.make_act(env), record_choice=False)
        row = {
            "checkpoint": path.name,
            "iteration": int(re.findall(r"\d+", path.stem)[0]),
            "samples": policy.samples,
            **score(batch),
            "seconds": time.perf_counter() - started,
        }
        rows.append(row)
        print(
            f"{run_dir.name} {path.name}: {row['samples'] / 1e6:.1f}M samples, success {row['success']:.3f}, "
            f"tracking {row['tracking_success']:.3f}, planar COM {100 * row['planar_com_dev_m']:.1f} cm",
            flush=True,
        )
    return {
        "run": run_dir.name,
        "task": first.task,
        "method": first.method,
        "seed": seed,
        "device": device,
        "randomization": True,
        "tracking_tolerance_m": TRACKING_TOLERANCE_M,
        "curve": rows,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--every", type=int, default=1, help="evaluate every K-th checkpoint (and the last)")
    args = parser.parse_args(argv)
    for run_dir in args.runs:
        result = evaluate_run(run_dir, args.episodes, args.device, args.seed, args.every)
        out = run_dir / "eval" / f"curve_seed{args.seed}.json"
        out.parent.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out, result)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
