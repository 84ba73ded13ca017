"""Where a training run's numbers go: the run's config files, metrics.csv, TensorBoard events, the progress bar.

The runner hands one metrics row per iteration to `TrainingLogger.log`; the logger owns every file but the
checkpoints. A resumed run keeps the CSV rows up to its checkpoint's iteration and appends after them, and
TensorBoard purges the events past it, so a run directory never holds an iteration twice.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any

import yaml

from warp_quad.utils.atomic_io import write_text_atomic

CSV_NAME = "metrics.csv"
CONFIG_NAME = "config.yaml"
RUN_INFO_NAME = "run_info.yaml"


def write_run_files(run_dir: str | os.PathLike, config_yaml: str, run_info: dict[str, Any]) -> None:
    """<run_dir>/config.yaml (the resolved config, to repeat the run) and run_info.yaml (derived facts)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(run_dir / CONFIG_NAME, config_yaml)
    write_text_atomic(run_dir / RUN_INFO_NAME, yaml.safe_dump(run_info, sort_keys=False))


def keep_csv_rows_up_to(path: Path, iteration: int) -> list[str] | None:
    """Drop the rows after `iteration` (all of them for 0); returns the kept file's columns, None when it is gone."""
    if iteration == 0 or not path.exists():
        if path.exists():
            path.unlink()
        return None
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        columns = reader.fieldnames
        rows = [r for r in reader if int(float(r["iteration"])) <= iteration]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, buffer.getvalue())
    return list(columns) if columns else None


class TrainingLogger:
    """metrics.csv + TensorBoard + tqdm bar of one run, from `iteration` / `samples` on (0 for a fresh run).

    Use as a context manager; `log(row)` takes the runner's metrics row, which must hold "iteration" and
    "samples" (the TensorBoard step), "samples_per_s" and "mean_episode_length" (the bar's postfix).
    """

    def __init__(
        self,
        run_dir: str | os.PathLike,
        *,
        iteration: int,
        samples: int,
        max_samples: int,
        progress: bool,
        description: str,
    ):
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.csv_path = self.run_dir / CSV_NAME
        self._csv_columns = keep_csv_rows_up_to(self.csv_path, iteration)
        from torch.utils.tensorboard import SummaryWriter
        from tqdm import tqdm

        self._writer = SummaryWriter(log_dir=str(self.run_dir), purge_step=iteration + 1 if iteration else None)
        self.max_samples = max_samples
        self._bar = tqdm(
            total=max_samples,
            initial=min(samples, max_samples),
            unit="samples",
            unit_scale=True,
            dynamic_ncols=True,
            disable=not progress,
            desc=description,
        )
        self._last_episode_length = math.nan  # the bar keeps the last finite one (no episode may end in an iteration)

    def log(self, row: dict[str, float]) -> None:
        self._append_csv(row)
        for name, value in row.items():
            if name not in ("iteration", "samples") and not math.isnan(value):
                self._writer.add_scalar(f"train/{name}", value, row["samples"])
        if not math.isnan(row["mean_episode_length"]):
            self._last_episode_length = row["mean_episode_length"]
        self._bar.update(min(row["samples"], self.max_samples) - self._bar.n)
        self._bar.set_postfix(
            sps=f"{row['samples_per_s']:.0f}", ep_len=f"{self._last_episode_length:.1f}", refresh=False
        )

    def _append_csv(self, row: dict[str, float]) -> None:
        new_file = self._csv_columns is None
        if new_file:
            self._csv_columns = list(row)  # later rows keep the first row's columns
        with open(self.csv_path, "a", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=self._csv_columns, extrasaction="ignore", lineterminator="\n")
            if new_file:
                writer.writeheader()
            # 7 significant digits: float32's precision for the learner's metrics, 1 ms for timings below 10^4 s;
            # half the bytes of repr
            writer.writerow({k: (format(v, ".7g") if isinstance(v, float) else v) for k, v in row.items()})

    def close(self) -> None:
        self._bar.close()
        self._writer.close()

    def __enter__(self) -> TrainingLogger:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
