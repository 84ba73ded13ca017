"""Table 1 and Figure 4 of the paper from evaluation JSONs and training runs: what `python -m warp_quad.report`
writes (docs/REPORT.md). Evaluations of one task and method are pooled (COM deviations averaged, successes summed,
one Wilson interval); training seeds are drawn as their mean with a +-1 standard deviation band.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from warp_quad.eval.failures import failures_markdown
from warp_quad.eval.learning import curves_markdown, learning_figure, read_learning_run
from warp_quad.eval.metrics import difference_interval, wilson_interval
from warp_quad.eval.record import (
    DETAIL_HEADER,
    PROTOCOL_EPISODES,
    PROTOCOL_MARKS,
    detail_row,
    format_percent_ci,
    protocol_deviations,
    read_record,
)
from warp_quad.utils.atomic_io import atomic_path
from warp_quad.utils.file_kinds import PNG_IMAGE

TASK_ORDER = ("walk4", "walk3", "walk2", "walk1")
METHOD_ORDER = ("ours", "ppo", "mappo", "mpc")
METHOD_COLOURS = {"ours": "tab:blue", "ppo": "tab:orange", "mappo": "tab:green", "mpc": "tab:red"}
FIGURE_METHODS = ("ours", "ppo", "mappo")  # methods that train (MPC has no learning curve)
MISSING = "—"

# The paper's Table 1 (Wang et al. 2024): X/Y/Z deviation (unit unstated) and success in percent;
# None = the paper reports "failed".
PAPER_TABLE1 = {
    "walk4": {
        "ours": ((0.04, 0.04, 0.26), 99.6),
        "ppo": ((0.04, 0.06, 0.38), 98.2),
        "mappo": ((0.07, 0.09, 0.33), 99.6),
        "mpc": ((0.02, 0.03, 0.24), 100.0),
    },
    "walk3": {
        "ours": ((0.05, 0.04, 0.36), 98.6),
        "ppo": ((0.06, 0.5, 0.58), 94.6),
        "mappo": ((0.17, 0.14, 0.63), 96.5),
        "mpc": ((0.04, 0.03, 0.44), 98.3),
    },
    "walk2": {
        "ours": ((1.15, 1.13, 0.62), 98.3),
        "ppo": ((6.4, 5.7, 3.5), 42.7),
        "mappo": ((4.8, 4.5, 1.44), 83.5),
        "mpc": ((1.07, 1.32, 0.82), 98.3),
    },
    "walk1": {
        "ours": ((5.8, 7.2, 1.82), 86.2),
        "ppo": ((17.4, 14.2, 6.7), None),
        "mappo": ((10.2, 13.7, 5.8), None),
        "mpc": ((6.3, 10.3, 4.6), 64.2),
    },
}


def _ordered(names, preferred) -> list[str]:
    names = set(names)
    return [n for n in preferred if n in names] + sorted(names - set(preferred))


# ----------------------------------------------------------------------------------------------- Table 1


def find_evaluations(roots) -> list[tuple[Path, dict]]:
    """(path, record) of every evaluation JSON under ``roots``; other JSON files are skipped."""
    found, seen = [], set()
    for root in roots:
        root = Path(root)
        paths = [root] if root.is_file() else sorted(root.rglob("*.json"))
        for path in paths:
            resolved = path.resolve()
            if resolved in seen:
                continue
            seen.add(resolved)
            record = read_record(path)
            if record is not None:
                found.append((path, record))
    return found


@dataclass
class Cell:
    """Pooled evaluations of one (task, method, randomisation) cell of Table 1."""

    records: list[dict] = field(default_factory=list)
    paths: list[Path] = field(default_factory=list)

    @property
    def episodes(self) -> int:
        return sum(r["episodes"] for r in self.records)

    @property
    def successes(self) -> int:
        return sum(r["success"]["count"] for r in self.records)

    @property
    def com_abs_dev_mean(self) -> np.ndarray:
        return np.mean([r["com_abs_dev"]["mean"] for r in self.records], axis=0)

    @property
    def penalised_contact(self) -> float | None:
        """Mean over the pooled runs of the fraction of steps with a penalised leg down (None: not recorded)."""
        values = [
            r["leg_contact"]["penalised_any"]
            for r in self.records
            if r.get("leg_contact") and r["leg_contact"]["penalised_legs"]
        ]
        return float(np.mean(values)) if values else None

    def tracking_counts(self) -> tuple[int, int] | None:
        """(tracking successes, episodes) pooled over the evaluations that record tracking, or None."""
        tracked = [r for r in self.records if r.get("tracking_success")]
        if not tracked:
            return None
        return sum(r["tracking_success"]["count"] for r in tracked), sum(r["episodes"] for r in tracked)

    def tracking_text(self) -> str:
        """Pooled tracking success (success within TRACKING_TOLERANCE_M planar COM deviation) with its interval."""
        counts = self.tracking_counts()
        return MISSING if counts is None else format_percent_ci(*counts, wilson_interval(*counts))

    def contact_text(self) -> str:
        value = self.penalised_contact
        return MISSING if value is None else f"{100 * value:.1f}%"

    def deviations(self) -> list[str]:
        """How the pooled evaluations differ from the paper's protocol (PROTOCOL_MARKS keys, in their order)."""
        found = {key for r in self.records for key in protocol_deviations(r, episodes=self.episodes)}
        return [key for key in PROTOCOL_MARKS if key in found]

    def text(self) -> str:
        dev = "/".join(f"{100 * v:.2f}" for v in self.com_abs_dev_mean)
        ci95 = wilson_interval(self.successes, self.episodes)
        seeds = f", {len(self.records)} runs" if len(self.records) > 1 else ""
        marks = "".join(PROTOCOL_MARKS[key][0] for key in self.deviations())
        return f"{dev}, {format_percent_ci(self.successes, self.episodes, ci95)} (n={self.episodes}{seeds})" + (
            f" {marks}" if marks else ""
        )


def group_cells(evaluations) -> dict[tuple[str, str, bool], Cell]:
    """Evaluations by (task, method, randomisation). Two evaluations of the same trained run (same
    training seed) with the same evaluation seed would count one policy twice: refused."""
    cells: dict[tuple[str, str, bool], Cell] = {}
    owners: dict[tuple, Path] = {}
    for path, record in evaluations:
        key = (record["task"], record["method"], record["randomization"])
        train_seed = record["extra"].get("train_seed")
        run_key = key + (train_seed, record["seed"])
        if run_key in owners:
            raise ValueError(
                f"two evaluations of task={key[0]} method={key[1]} training seed={train_seed} "
                f"evaluation seed={record['seed']} randomization={key[2]}: {owners[run_key]} and "
                f"{path}; pass only one of them"
            )
        owners[run_key] = path
        cell = cells.setdefault(key, Cell())
        cell.records.append(record)
        cell.paths.append(path)
    return cells


def paper_text(task: str, method: str) -> str:
    entry = PAPER_TABLE1.get(task, {}).get(method)
    if entry is None:
        return MISSING
    dev, success = entry
    return "/".join(f"{v:g}" for v in dev) + ", " + ("failed" if success is None else f"{success:g}%")


def protocol_note(cells: dict[tuple[str, str, bool], Cell]) -> str:
    """The note under Table 1 on marked cells: what each mark means and which evaluations carry it."""
    marked = {key: cell for key, cell in cells.items() if cell.deviations()}
    if not marked:
        return ""
    lines = [
        f"\nMarked cells are not comparable with the paper's protocol ({PROTOCOL_EPISODES} or more episodes of "
        "the task's own length, domain randomisation on): "
        + "; ".join(f"{mark} {meaning}" for mark, meaning in PROTOCOL_MARKS.values())
        + ".\n"
    ]
    for (task, method, randomization), cell in sorted(marked.items()):
        found = "; ".join(PROTOCOL_MARKS[key][1] for key in cell.deviations())
        lines.append(
            f"- {task} / {method} (randomisation {'on' if randomization else 'off'}): {found} ("
            + ", ".join(str(path) for path in cell.paths)
            + ")\n"
        )
    return "".join(lines)


def _difference_text(ours: tuple[int, int], theirs: tuple[int, int]) -> str:
    """'+2.3 points [-0.4, 5.1]: no difference shown' for ours - theirs, with its 95 % interval."""
    low, high = difference_interval(*ours, *theirs)
    difference = ours[0] / ours[1] - theirs[0] / theirs[1]
    verdict = "ours higher" if low > 0 else "ours lower" if high < 0 else "no difference shown"
    return f"{100 * difference:+.1f} points [{100 * low:+.1f}, {100 * high:+.1f}]: {verdict}"


def _against_paper(cell: Cell, task: str) -> str:
    entry = PAPER_TABLE1.get(task, {}).get("ours")
    if entry is None or entry[1] is None:
        return MISSING
    low, high = wilson_interval(cell.successes, cell.episodes)
    paper = entry[1] / 100
    where = (
        "inside our interval" if low <= paper <= high else "below our interval" if paper < low else "above our interval"
    )
    return f"{entry[1]:g}%, {where}"


def comparison_markdown(cells: dict[tuple[str, str, bool], Cell], tasks, methods) -> str:
    """Ours against every other method of the same task (in a study grouped by run: every other run): the
    difference in success and in tracking success with Newcombe's 95 % interval, and where the paper's success
    for ours lies against our interval."""
    rows = []
    for randomization in sorted({k[2] for k in cells}, reverse=True):
        for task in tasks:
            ours = cells.get((task, "ours", randomization))
            if ours is None:
                continue
            for method in methods:
                theirs = cells.get((task, method, randomization))
                if method == "ours" or theirs is None:
                    continue
                mine, other = ours.tracking_counts(), theirs.tracking_counts()
                tracking = MISSING if mine is None or other is None else _difference_text(mine, other)
                success = _difference_text((ours.successes, ours.episodes), (theirs.successes, theirs.episodes))
                rows.append(f"| {task} | {method} | {'on' if randomization else 'off'} | {success} | {tracking} |")
    paper = [
        f"| {task} | {'on' if randomization else 'off'} | {_against_paper(cell, task)} |"
        for (task, method, randomization), cell in sorted(cells.items(), key=lambda kv: tasks.index(kv[0][0]))
        if method == "ours"
    ]
    if not paper:
        return ""
    out = "\n## Ours against the other methods\n\n"
    if rows:
        out += (
            "Success and tracking success of ours minus the other's (a baseline, or in a study another run), in "
            "percentage points, with Newcombe's 95 % interval for a difference of two proportions (from the two "
            "Wilson intervals); a verdict only where the interval excludes 0.\n\n"
            "| task | against | randomisation | success: ours - it | tracking success: ours - it |\n"
            "|---|---|---|---|---|\n" + "\n".join(rows) + "\n\n"
        )
    else:
        out += "No other method has a cell of the tasks ours was evaluated on.\n\n"
    return (
        out + "The paper's success for ours against our 95 % interval:\n\n"
        "| task | randomisation | paper (ours) |\n|---|---|---|\n" + "\n".join(paper) + "\n"
    )


def table1_markdown(evaluations) -> str:
    """Table 1 (tasks x methods, ours beside the paper) plus the per-evaluation detail table."""
    cells = group_cells(evaluations)
    tasks = _ordered({k[0] for k in cells} | set(TASK_ORDER), TASK_ORDER)
    methods = _ordered({k[1] for k in cells} | set(METHOD_ORDER), METHOD_ORDER)
    conditions = sorted({k[2] for k in cells}, reverse=True) or [True]
    out = io.StringIO()
    out.write("# Table 1: centre-of-mass deviation and success rate\n\n")
    out.write(
        "Our cells: mean absolute COM deviation from its target X/Y/Z in **cm** (mean over episodes), "
        "success rate with its 95% Wilson interval, number of episodes. Paper cells: the values of "
        "Wang et al. (2024), Table 1, whose units are not stated. Tracking cells (beyond the paper): episodes "
        "that succeed with a mean planar COM deviation under 10 cm, so that standing still while the target "
        "moves away is not counted as walking. Penalised-contact cells (beyond the paper): "
        "fraction of the evaluated steps on which at least one of the task's penalised legs touched the "
        f"ground. {MISSING} = not evaluated (or no penalised leg).\n"
    )
    for randomization in conditions:
        out.write(f"\n## Domain randomisation {'on' if randomization else 'off'}\n\n")
        header = ["task"]
        for method in methods:
            header += [method, f"{method} (paper)", f"{method} tracking", f"{method} penalised contact"]
        out.write("| " + " | ".join(header) + " |\n|" + "---|" * len(header) + "\n")
        for task in tasks:
            row = [task]
            for method in methods:
                cell = cells.get((task, method, randomization))
                row += [
                    MISSING if cell is None else cell.text(),
                    paper_text(task, method),
                    MISSING if cell is None else cell.tracking_text(),
                    MISSING if cell is None else cell.contact_text(),
                ]
            out.write("| " + " | ".join(row) + " |\n")
    out.write(protocol_note(cells))
    out.write(comparison_markdown(cells, tasks, methods))
    out.write("\n## Evaluations\n\n")
    if evaluations:
        out.write(DETAIL_HEADER + "\n")
        order = {t: i for i, t in enumerate(tasks)} | {m: i for i, m in enumerate(methods)}

        def sort_key(item):
            path, record = item
            train_seed = record["extra"].get("train_seed")
            return (
                order[record["task"]],
                order[record["method"]],
                -1 if train_seed is None else train_seed,
                record["seed"],
                str(path),
            )

        for _path, record in sorted(evaluations, key=sort_key):
            out.write(detail_row(record) + "\n")
    else:
        out.write("No evaluation JSONs were found.\n")
    return out.getvalue()


def sampled_actions_markdown(evaluations) -> str:
    """The evaluations whose actions were drawn from the policy's distribution (evaluate --sample-actions), one row
    each, by what was sampled: beside the deterministic rows of Table 1 they show how much of a policy's success
    its exploration noise carries."""
    out = io.StringIO()
    out.write("# Evaluations with sampled actions\n\n")
    out.write(
        "`evaluate --sample-actions`: the RMP choice, the continuous action or both drawn from the policy's "
        "distribution as in training, instead of its mode. Not Table 1's protocol, which is deterministic; compare "
        "each row with the deterministic evaluation of the same checkpoint.\n\n"
    )
    header, separator = DETAIL_HEADER.split("\n")
    out.write("| sampled " + header + "\n|---" + separator + "\n")

    def order(item):
        path, record = item
        return (record["task"], record["method"], record["extra"].get("train_seed") or 0, record["seed"], str(path))

    for _path, record in sorted(evaluations, key=order):
        out.write(f"| {record['extra']['action_sampling']} " + detail_row(record) + "\n")
    return out.getvalue()


# ---------------------------------------------------------------------------------------------- Figure 4


@dataclass
class TrainingRun:
    directory: Path
    task: str
    method: str
    seed: int
    samples: np.ndarray  # [M] environment samples, increasing
    mean_episode_length: np.ndarray  # [M]
    wall_time: np.ndarray | None = None  # [M] seconds of training, when the CSV has them
    success_fraction: np.ndarray | None = None  # [M] training-time success over the last episodes


GROUPINGS = ("method", "run")


def run_label(directory: Path, task: str) -> str:
    """A run directory's name without the task prefix and the seed suffix: walk2_ours_stdfree_seed0 -> ours_stdfree."""
    name = directory.name
    if name.startswith(f"{task}_"):
        name = name[len(task) + 1 :]
    stem, _, seed = name.rpartition("_seed")
    return stem if stem and seed.isdigit() else name


def evaluation_run_dir(path: Path) -> Path:
    """The run directory of an evaluation JSON: <run>/eval/<file>.json -> <run>."""
    return path.parent.parent if path.parent.name == "eval" else path.parent


def regroup(evaluations, runs, group_by: str):
    """With group_by "run", name evaluations and training runs after their run directories (see the docstring)."""
    if group_by not in GROUPINGS:
        raise ValueError(f"--group-by must be one of {', '.join(GROUPINGS)}, got {group_by!r}")
    if group_by == "method":
        return evaluations, runs
    evaluations = [
        (path, dict(record, method=run_label(evaluation_run_dir(path), record["task"]))) for path, record in evaluations
    ]
    runs = [dataclasses.replace(run, method=run_label(run.directory, run.task)) for run in runs]
    return evaluations, runs


def _config_value(config: dict, key: str):
    """``key`` at the top of config.yaml, or one level down (``task: {name: walk2}``, ``train: {seed: 1}``, and
    warp_quad's sections: ``env: {task: {name: walk2}, seed: 1}``, ``run: {method: ours}``)."""
    for values in (config, *(section for section in config.values() if isinstance(section, dict))):
        value = values.get(key)
        if isinstance(value, dict):
            value = value.get("name")
        if value is not None:
            return value
    return None


def _check_row(csv_path: Path, line: int, samples: float, length: float, num_envs: int) -> None:
    """Refuse values no training run can produce, instead of plotting them."""
    if not (math.isfinite(samples) and samples >= 0):
        raise ValueError(f"{csv_path}:{line}: samples must be a finite count >= 0, got {samples!r}")
    if math.isnan(length):  # no episode finished in that iteration
        return
    if not (math.isfinite(length) and length >= 0):
        raise ValueError(
            f"{csv_path}:{line}: mean_episode_length must be a finite length >= 0 (or nan), got {length!r}"
        )
    steps_per_world = samples / num_envs  # no episode can be longer than the steps its world has taken
    if length > steps_per_world + 1e-6:
        raise ValueError(
            f"{csv_path}:{line}: mean_episode_length {length!r} exceeds the {steps_per_world:g} control "
            f"steps each of the {num_envs} worlds had taken ({samples:g} samples); the file is damaged"
        )


def read_training_run(directory: str | Path) -> TrainingRun:
    directory = Path(directory)
    config_path, csv_path = directory / "config.yaml", directory / "metrics.csv"
    try:
        config = yaml.safe_load(config_path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as error:
        raise ValueError(f"{config_path}: not a readable YAML file ({error})") from error
    if not isinstance(config, dict):
        raise ValueError(f"{config_path}: expected a mapping, got {type(config).__name__}")
    values = {key: _config_value(config, key) for key in ("task", "method", "seed")}
    for key, value in values.items():
        if value is None:
            raise ValueError(f"{config_path}: no {key!r} (expected at the top level or one level down)")
    try:
        rows = list(csv.DictReader(csv_path.read_text(encoding="utf-8").splitlines()))
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise ValueError(f"{csv_path}: not a readable CSV file ({error})") from error
    if not rows or not {"samples", "mean_episode_length"} <= set(rows[0]):
        columns = sorted(rows[0]) if rows else []
        raise ValueError(f"{csv_path}: needs columns 'samples' and 'mean_episode_length', has {columns}")
    num_envs = _config_value(config, "num_envs")
    num_envs = num_envs if isinstance(num_envs, int) and not isinstance(num_envs, bool) and num_envs > 0 else 1
    has_wall = {"wall_time", "success_fraction"} <= set(rows[0])

    def number(row, key, line):
        try:
            return float(row[key]) if row[key] not in ("", None) else math.nan
        except (TypeError, ValueError) as error:
            raise ValueError(f"{csv_path}:{line}: bad number in {key!r} ({error})") from error

    samples, lengths, walls, successes = [], [], [], []
    for line, row in enumerate(rows, start=2):
        sample_count, length = number(row, "samples", line), number(row, "mean_episode_length", line)
        _check_row(csv_path, line, sample_count, length, num_envs)
        if math.isfinite(length):  # no episode ended yet in that iteration: no point
            samples.append(sample_count)
            lengths.append(length)
            if has_wall:
                walls.append(number(row, "wall_time", line))
                successes.append(number(row, "success_fraction", line))
    samples, lengths = np.asarray(samples), np.asarray(lengths)
    if np.any(np.diff(samples) <= 0):
        raise ValueError(f"{csv_path}: 'samples' must increase from row to row")
    wall = np.asarray(walls) if has_wall else None
    if wall is not None and (not np.isfinite(wall).all() or np.any(np.diff(wall) <= 0)):
        wall = None  # a CSV spliced from a resumed run may restart its clock: no wall-time curve then
    return TrainingRun(
        directory,
        str(values["task"]),
        str(values["method"]),
        int(values["seed"]),
        samples,
        lengths,
        wall,
        np.asarray(successes) if wall is not None else None,
    )


def find_training_runs(roots, skipped: list[str] | None = None) -> list[TrainingRun]:
    """Training runs under ``roots``; runs with no finished episode yet are left out (noted in ``skipped``)."""
    runs, seen = [], set()
    for root in roots:
        if not Path(root).is_dir():
            continue
        for csv_path in sorted(Path(root).rglob("metrics.csv")):
            directory = csv_path.parent.resolve()
            if directory in seen or not (directory / "config.yaml").exists():
                continue
            seen.add(directory)
            run = read_training_run(csv_path.parent)
            if run.samples.size:
                runs.append(run)
            elif skipped is not None:
                skipped.append(f"{csv_path.parent}: no finished episode yet (mean_episode_length empty or nan)")
    return runs


def seed_band(
    runs: list[TrainingRun], points: int = 200, x: str = "samples", y: str = "mean_episode_length"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(x grid, mean of y, std of y, seeds counted, lowest y, highest y) on a common grid; each seed counts only
    inside its own x range."""
    xs = [getattr(r, x) for r in runs]
    low = min(v[0] for v in xs)
    high = max(v[-1] for v in xs)
    grid = np.unique(np.concatenate([np.linspace(low, high, points)] + xs))
    curves = np.full((len(runs), grid.size), np.nan)
    for i, run in enumerate(runs):
        inside = (grid >= xs[i][0]) & (grid <= xs[i][-1])
        curves[i, inside] = np.interp(grid[inside], xs[i], getattr(run, y))
    counted = np.isfinite(curves).sum(axis=0)
    mean = np.nanmean(curves, axis=0)
    std = np.zeros_like(mean)
    several = counted > 1
    std[several] = np.nanstd(curves[:, several], axis=0, ddof=1)
    return grid, mean, std, counted, np.nanmin(curves, axis=0), np.nanmax(curves, axis=0)


def figure4(runs: list[TrainingRun], x: str = "samples", y: str = "mean_episode_length"):
    """Matplotlib figure, one panel per task: mean episode length vs environment samples (the paper's Figure 4), or
    with x="wall_time", y="success_fraction", training-time success vs seconds of training."""
    from matplotlib.figure import Figure  # object API: no pyplot state, no display needed

    tasks = _ordered({r.task for r in runs}, TASK_ORDER)
    largest = max(float(getattr(r, x)[-1]) for r in runs)
    if x == "samples":
        unit, scale = next((u, v) for u, v in (("M", 1e6), ("k", 1e3), ("", 1.0)) if largest >= v or v == 1.0)
        x_label = f"environment samples [{unit}]" if unit else "environment samples"
    else:
        scale, x_label = 1.0, "training wall-clock time [s]"
    figure = Figure(figsize=(4.2 * len(tasks), 3.6), layout="constrained")
    axes = figure.subplots(1, len(tasks), squeeze=False)[0]
    for axis, task in zip(axes, tasks):
        methods = _ordered({r.method for r in runs if r.task == task}, FIGURE_METHODS)
        for method in methods:
            group = sorted((r for r in runs if r.task == task and r.method == method), key=lambda r: r.seed)
            grid, mean, std, counted, lowest, highest = seed_band(group, x=x, y=y)
            colour = METHOD_COLOURS.get(method)
            label = f"{method} ({len(group)} seed{'s' if len(group) > 1 else ''})"
            axis.plot(grid / scale, mean, color=colour, label=label, linewidth=1.6)
            if len(group) > 1:
                # +-1 std, kept inside what the seeds reached: no band above a 1,000-step episode or below zero
                several = counted > 1
                axis.fill_between(
                    grid / scale,
                    np.where(several, np.maximum(mean - std, lowest), np.nan),
                    np.where(several, np.minimum(mean + std, highest), np.nan),
                    color=colour,
                    alpha=0.25,
                    linewidth=0,
                )
        axis.set_title(task)
        axis.set_xlabel(x_label)
        axis.grid(alpha=0.3)
        axis.legend(loc="best", fontsize="small")
    axes[0].set_ylabel(
        "mean episode length [steps]" if y == "mean_episode_length" else "training-time success fraction"
    )
    return figure


def save_figure(figure, path: Path) -> Path:
    with atomic_path(path) as temp:
        figure.savefig(temp, format=path.suffix.lstrip("."), dpi=150)
    return path


# ------------------------------------------------------------------------------------------------- outputs

# what --out receives, and the kind of each file (file_kinds; None: not told apart)
REPORT_FILES = {
    "table1.md": None,
    "failures.md": None,
    "sampled_actions.md": None,
    "curves.md": None,
    "figure4.png": PNG_IMAGE,
    "figure4.svg": None,
    "figure4_wall.png": PNG_IMAGE,
    "figure4_wall.svg": None,
    "learning.png": PNG_IMAGE,
    "learning.svg": None,
}


def report_outputs(roots: list[Path], group_by: str = "method") -> dict[str, object]:
    """Table 1 (markdown) and the figures (matplotlib) of whatever the roots hold, by output name (no suffix for a
    figure, which is written as .png and .svg); training runs that cannot be read are noted on stderr."""
    evaluations = find_evaluations(roots)
    skipped: list[str] = []
    runs = find_training_runs(roots, skipped)
    for note in skipped:
        print(f"note: skipped training run {note}", file=sys.stderr)
    evaluations, runs = regroup(evaluations, runs, group_by)
    if not evaluations and not runs:
        raise ValueError(
            f"no evaluation JSON and no training run with a finished episode (metrics.csv + "
            f"config.yaml) under {', '.join(map(str, roots))}"
        )
    # evaluations with sampled actions (evaluate --sample-actions) measure the noise's share of training's success:
    # listed apart, never pooled into a cell of the deterministic protocol
    sampled = [(path, record) for path, record in evaluations if record["extra"].get("action_sampling")]
    evaluations = [(path, record) for path, record in evaluations if not record["extra"].get("action_sampling")]
    under_failure = [(path, record) for path, record in evaluations if "failure" in record]
    outputs = {"table1.md": table1_markdown([e for e in evaluations if "failure" not in e[1]])}  # the paper's protocol
    if under_failure:
        outputs["failures.md"] = failures_markdown([record for _path, record in under_failure])
    if sampled:
        outputs["sampled_actions.md"] = sampled_actions_markdown(sampled)
    if runs:
        outputs["figure4"] = figure4(runs)
        timed = [r for r in runs if r.wall_time is not None and r.wall_time.size]
        if timed:
            outputs["figure4_wall"] = figure4(timed, x="wall_time", y="success_fraction")
        learning = [read_learning_run(r.directory, r.task, r.method, r.seed) for r in runs]
        learning = [r for r in learning if r is not None]  # runs whose CSV logs the exploration noise
        if learning:
            outputs["learning"] = learning_figure(learning)
        if any(run.evaluated for run in learning):  # runs with evaluation curves (tools/eval_curve.py)
            outputs["curves.md"] = curves_markdown(learning)
    return outputs


def write_outputs(out_dir: Path, outputs: dict[str, object]) -> list[Path]:
    """All outputs written together at the end (atomic_path each: none if one fails); the paths written."""
    written = []
    with contextlib.ExitStack() as replace_at_the_end:
        for name, content in outputs.items():
            for path in (
                [out_dir / name] if isinstance(content, str) else [out_dir / f"{name}.png", out_dir / f"{name}.svg"]
            ):
                temp = replace_at_the_end.enter_context(atomic_path(path))
                if isinstance(content, str):
                    temp.write_text(content, encoding="utf-8")
                else:
                    content.savefig(temp, format=path.suffix.lstrip("."), dpi=150)
                written.append(path)
    return written
