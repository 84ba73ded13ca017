"""TrainingLogger: one CSV row per iteration across resumes, fixed columns, run files beside them."""

import csv
import math

import yaml

from warp_quad.learn.logger import TrainingLogger, write_run_files


def _row(iteration, **extra):
    return {
        "iteration": iteration,
        "samples": 10 * iteration,
        "samples_per_s": 5.0,
        "mean_episode_length": math.nan if iteration == 1 else 2.0 * iteration,
        **extra,
    }


def _csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_resumed_logger_drops_rows_after_its_iteration_and_keeps_the_columns(tmp_path):
    with TrainingLogger(tmp_path, iteration=0, samples=0, max_samples=40, progress=False, description="t") as log:
        for it in (1, 2, 3):
            log.log(_row(it))
    assert [r["iteration"] for r in _csv(tmp_path / "metrics.csv")] == ["1", "2", "3"]
    assert _csv(tmp_path / "metrics.csv")[0]["mean_episode_length"] == "nan"

    with TrainingLogger(tmp_path, iteration=1, samples=10, max_samples=40, progress=False, description="t") as log:
        log.log(_row(2, late_metric=1.0))  # a column the first row lacked is not added mid-file
    rows = _csv(tmp_path / "metrics.csv")
    assert [r["iteration"] for r in rows] == ["1", "2"]
    assert list(rows[0]) == ["iteration", "samples", "samples_per_s", "mean_episode_length"]
    assert list(tmp_path.glob("events.out.tfevents.*"))


def test_fresh_logger_starts_a_new_csv(tmp_path):
    (tmp_path / "metrics.csv").write_text("iteration,old\n7,1\n")
    with TrainingLogger(tmp_path, iteration=0, samples=0, max_samples=10, progress=False, description="t") as log:
        log.log(_row(1))
    assert [r["iteration"] for r in _csv(tmp_path / "metrics.csv")] == ["1"]


def test_csv_floats_keep_seven_significant_digits(tmp_path):
    values = {"wall_time": 192.9617440670002, "termination_rate": 2.0345052083333332e-05, "returns": -3443.171226806641}
    with TrainingLogger(tmp_path, iteration=0, samples=0, max_samples=10, progress=False, description="t") as log:
        log.log(_row(1, **values, episodes=float("inf")))
    row = _csv(tmp_path / "metrics.csv")[0]
    assert (row["wall_time"], row["termination_rate"], row["returns"]) == ("192.9617", "2.034505e-05", "-3443.171")
    for name, value in values.items():
        assert math.isclose(float(row[name]), value, rel_tol=1e-6)
    assert row["episodes"] == "inf" and row["samples"] == "10"  # non-finite and integer values as they are


def test_run_files_hold_the_config_and_run_info(tmp_path):
    write_run_files(tmp_path / "run", "task: walk2\n", {"num_choices": 2})
    assert yaml.safe_load((tmp_path / "run" / "config.yaml").read_text()) == {"task": "walk2"}
    assert yaml.safe_load((tmp_path / "run" / "run_info.yaml").read_text()) == {"num_choices": 2}
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["config.yaml", "run_info.yaml"]
