"""Deterministic evaluation of every checkpoint of a run: the learning curve as a user's policy would score.

    python tools/eval_curve.py RUN_DIR [RUN_DIR ...] [--episodes 300] [--device cuda:0] [--seed 0] [--every K]

For each run, the chosen `checkpoints/iter_*.pt` (every K-th, and always the last) are evaluated together: one
evaluation env (built from the last checkpoint, as `python -m warp_quad.evaluate` builds it) of --episodes
worlds per checkpoint, each checkpoint's policy driving its own block of worlds with the mode of each head, one
episode per world. On a GPU that is one rollout of a few thousand worlds where one rollout of --episodes worlds
per checkpoint was latency-bound (11 s each on the H200 of 2026-12-24, beside a training run, 17 of them for a
100M-sample run); batched, 17 checkpoints x 300 worlds took about 50 s beside training on the same card. The last
checkpoint drives the first block, the worlds `evaluate --episodes N --seed S` runs, so its point repeats the final
evaluation; the others see
other randomised episodes of the same distribution (block k of a rollout: its worlds k x N ... (k + 1) x N - 1).
At most --batch checkpoints share a rollout; the next ones start a rollout of their own. Writes
RUN_DIR/eval/curve_seed<S>.json: per checkpoint the iteration, the training samples, success (no fall within the
task's time limit) with its Wilson interval, tracking success (success and a mean planar COM deviation under
TRACKING_TOLERANCE_M), the mean COM deviation and the mean episode length.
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


def blocks_act(acts: list, episodes: int):
    """One act over consecutive blocks of `episodes` worlds, block k driven by acts[k] (deterministic, per world)."""

    def act(obs, state):
        parts = [
            a(obs[k * episodes : (k + 1) * episodes], state[k * episodes : (k + 1) * episodes])
            for k, a in enumerate(acts)
        ]
        choices = [choice for _, choice in parts]
        choice = None if choices[0] is None else torch.cat(choices)
        actions = [action for action, _ in parts]
        if isinstance(actions[0], tuple):  # ours: (RMP choice, joint offsets)
            return tuple(torch.cat(field) for field in zip(*actions)), choice
        return torch.cat(actions), choice

    return act


def evaluate_run(
    run_dir: Path, episodes: int, device: str, seed: int, every: int, batch: int = 64, episode_seconds=None
) -> dict:
    paths = checkpoints(run_dir, every)
    if not paths:
        raise FileNotFoundError(f"{run_dir}: no checkpoints/iter_*.pt")
    order = [paths[-1], *paths[:-1]]  # the last checkpoint on the first block: the final evaluation's worlds
    rows = {}
    first = None
    for start in range(0, len(order), batch):
        group = order[start : start + batch]
        started = time.perf_counter()
        policies = [load_policy(path, device) for path in group]
        if first is None:
            first = policies[0]
        env = make_eval_env(
            policies[0],
            num_envs=episodes * len(group),
            device=device,
            seed=seed,
            randomize=True,
            episode_seconds=episode_seconds,
        )
        torch.manual_seed(seed)
        records = rollout_first_episodes(env, blocks_act([p.make_act(env) for p in policies], episodes), False)
        seconds = time.perf_counter() - started
        for k, (path, policy) in enumerate(zip(group, policies)):
            block = {name: value[:, k * episodes : (k + 1) * episodes] for name, value in records.items()}
            rows[path] = {
                "checkpoint": path.name,
                "iteration": int(re.findall(r"\d+", path.stem)[0]),
                "samples": policy.samples,
                **score(block),
                "seconds": seconds / len(group),  # the shared rollout's wall time, split evenly
            }
        del env
    for path in paths:
        row = rows[path]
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
        "worlds": "one block of --episodes worlds per checkpoint, the last checkpoint on the first",
        "curve": [rows[path] for path in paths],
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--every", type=int, default=1, help="evaluate every K-th checkpoint (and the last)")
    parser.add_argument("--batch", type=int, default=64, help="checkpoints evaluated in one rollout, at most")
    parser.add_argument("--episode-seconds", type=float, help="override the task's time limit (smoke tests only)")
    args = parser.parse_args(argv)
    for name in ("episodes", "every", "batch"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1, got {getattr(args, name)}")
    for run_dir in args.runs:
        result = evaluate_run(
            run_dir, args.episodes, args.device, args.seed, args.every, args.batch, args.episode_seconds
        )
        out = run_dir / "eval" / f"curve_seed{args.seed}.json"
        out.parent.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out, result)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
