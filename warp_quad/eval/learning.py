"""The learner's curves of training runs: exploration noise, success and episode length against samples.

What `python -m warp_quad.report` draws as OUT/learning.png / .svg for runs whose `metrics.csv` logs the noise
(`action_noise`, else `action_std`): one column per task, one line per run, named after its directory as
`--group-by run` names it (walk4_ours-gaussian_seed0 -> ours-gaussian, seed 0). The success row has the
training-time success fraction (stochastic policy, last 100 episodes) as a line and, where the run has an
`eval/curve_seed*.json` (tools/eval_curve.py), the deterministic policy's evaluation success as markers on the
same colour, so the gap between what training reports and what a user's policy does is visible. The same curves
as a table (`curves_markdown`, OUT/curves.md): samples to 95 % success and tracking, the best and the final checkpoint.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

TASK_ORDER = ("walk4", "walk3", "walk2", "walk1")
NOISE_COLUMNS = ("action_noise", "action_std")  # the env action's RMS noise; older CSVs have the Gaussian's std


@dataclass
class LearningRun:
    directory: Path
    task: str
    label: str
    seed: int
    samples: np.ndarray
    noise: np.ndarray  # [iterations] env-action noise (or the Gaussian's std, see noise_column)
    noise_column: str
    success: np.ndarray  # training-time success fraction (nan before the first finished episode)
    episode_length: np.ndarray
    evaluated: list[tuple[float, float]] = field(default_factory=list)  # (samples, deterministic success)
    tracked: list[tuple[float, float]] = field(default_factory=list)  # (samples, tracking success), where recorded


def _float(text) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def read_learning_run(directory: Path, task: str, label: str, seed: int) -> LearningRun | None:
    """The run's curves, or None when its metrics.csv logs no exploration noise."""
    rows = list(csv.DictReader((directory / "metrics.csv").read_text(encoding="utf-8").splitlines()))
    column = next((c for c in NOISE_COLUMNS if rows and c in rows[0]), None)
    if column is None:
        return None
    evaluated, tracked = [], []
    for path in sorted((directory / "eval").glob("curve_seed*.json")):
        curve = json.loads(path.read_text(encoding="utf-8")).get("curve", [])
        evaluated += [(float(point["samples"]), float(point["success"])) for point in curve]
        tracked += [(float(p["samples"]), float(p["tracking_success"])) for p in curve if "tracking_success" in p]
    return LearningRun(
        directory,
        task,
        label,
        seed,
        samples=np.array([_float(r["samples"]) for r in rows]),
        noise=np.array([_float(r[column]) for r in rows]),
        noise_column=column,
        success=np.array([_float(r.get("success_fraction")) for r in rows]),
        episode_length=np.array([_float(r.get("mean_episode_length")) for r in rows]),
        evaluated=sorted(evaluated),
        tracked=sorted(tracked),
    )


def learning_figure(runs: list[LearningRun]):
    """Matplotlib figure: rows noise / success / episode length, one column per task."""
    from matplotlib.figure import Figure  # object API: no pyplot state, no display needed

    tasks = [t for t in TASK_ORDER if any(r.task == t for r in runs)] + sorted({r.task for r in runs} - set(TASK_ORDER))
    figure = Figure(figsize=(4.2 * len(tasks), 9.0), layout="constrained")
    axes = figure.subplots(3, len(tasks), squeeze=False)
    labels = sorted({r.label for r in runs})
    colours = {label: f"C{i % 10}" for i, label in enumerate(labels)}
    for column, task in enumerate(tasks):
        for run in sorted((r for r in runs if r.task == task), key=lambda r: (r.label, r.seed)):
            x = run.samples / 1e6
            name = f"{run.label} (seed {run.seed})"
            style = dict(color=colours[run.label], linewidth=1.4)
            axes[0, column].plot(x, run.noise, label=name, **style)
            axes[1, column].plot(x, run.success, **style)
            if run.evaluated:
                ex, ey = zip(*run.evaluated)
                axes[1, column].plot(
                    np.array(ex) / 1e6,
                    ey,
                    marker="o",
                    linestyle="--",
                    markersize=4,
                    color=colours[run.label],
                    linewidth=0.8,
                )
            axes[2, column].plot(x, run.episode_length, **style)
        axes[0, column].set_title(task)
        axes[0, column].legend(loc="best", fontsize="small")
        for row in range(3):
            axes[row, column].grid(alpha=0.3)
        axes[2, column].set_xlabel("environment samples [M]")
    noise_names = {r.noise_column for r in runs}
    axes[0, 0].set_ylabel("env action noise (RMS)" if noise_names == {"action_noise"} else "action noise / std")
    axes[1, 0].set_ylabel("success: training (line), deterministic eval (o)")
    axes[2, 0].set_ylabel("mean episode length [steps]")
    return figure


def _first_at(points: list[tuple[float, float]], level: float) -> str:
    reached = [samples for samples, value in points if value >= level]
    return f"{reached[0] / 1e6:.1f}M" if reached else "not reached"


def curves_markdown(runs: list[LearningRun], level: float = 0.95) -> str:
    """What the evaluation curves say, one row per run with an `eval/curve_seed*.json`: the first evaluated
    checkpoint at `level` success and tracking (the crossing lies up to one evaluated interval before it), the best
    checkpoint, the last one, and how far the last one is below the best."""
    lines = [
        "# Evaluation curves: samples to a success level, best and final checkpoint",
        "",
        "Deterministic policy, the episodes of each evaluated checkpoint (tools/eval_curve.py, `eval/curve_seed*.json`;"
        " usually 300 randomised episodes at every second saved checkpoint). *First at* is the first evaluated "
        f"checkpoint at or above {level:.0%}, so the crossing lies up to one evaluated interval before it. Tracking:"
        " success with a mean planar COM deviation under 10 cm. A curve that starts late (a run resumed from an"
        " earlier lease evaluates only its own checkpoints) cannot show an earlier crossing. *Best - final*: how much"
        " the last checkpoint, the one Table 1 evaluates, is below the best one.",
        "",
        f"| task | run | seed | evaluated checkpoints | {level:.0%} success first at | {level:.0%} tracking first at "
        "| best success (at) | final success (at) | best - final [points] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    order = {task: k for k, task in enumerate(TASK_ORDER)}
    for run in sorted(runs, key=lambda r: (order.get(r.task, len(order)), r.task, r.label, r.seed)):
        if not run.evaluated:
            continue
        best = max(run.evaluated, key=lambda point: (point[1], -point[0]))  # the earliest of the best
        final = run.evaluated[-1]
        tracking = _first_at(run.tracked, level) if run.tracked else "—"
        lines.append(
            f"| {run.task} | {run.label} | {run.seed} | {len(run.evaluated)} from {run.evaluated[0][0] / 1e6:.1f}M | "
            f"{_first_at(run.evaluated, level)} | "
            f"{tracking} | {best[1]:.1%} ({best[0] / 1e6:.1f}M) | {final[1]:.1%} ({final[0] / 1e6:.1f}M) | "
            f"{100 * (best[1] - final[1]):.1f} |"
        )
    return "\n".join(lines) + "\n"
