"""A run directory is held by one training process at a time (an flock on <run>/.train.lock), and resuming an older
checkpoint never rolls a run back: both with real processes, the run's files byte-identical afterwards."""

import csv
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from warp_quad import train
from warp_quad.learn.run_dir import LOCK_FILE, RunDirBusy, RunDirError, check_not_in_use, hold_run_dir

sys.path.insert(0, str(Path(__file__).parent))
from test_bad_inputs import TINY  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
COMMAND = [sys.executable, "-m", "warp_quad.train"]


def _snapshot(folder: Path, skip=(LOCK_FILE,)) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name not in skip
    }


def _iterations(run_dir: Path) -> list[int]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return [int(r["iteration"]) for r in csv.DictReader(f)]


def _wait_for(condition, process, seconds=120.0):
    deadline = time.monotonic() + seconds
    while not condition():
        assert process.poll() is None, process.communicate()[1]
        assert time.monotonic() < deadline, "the training process did not get that far in time"
        time.sleep(0.2)


def test_a_second_train_into_a_run_being_trained_gets_one_line_naming_the_other_process(capsys, tmp_path):
    run = tmp_path / "run"
    first = subprocess.Popen(
        [*COMMAND, "--run-dir", str(run), *TINY, "--max-samples", "1e9", "learner.save_interval=1"],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        latest = run / "checkpoints" / "latest.pt"
        _wait_for(latest.exists, first)
        for argv in (["--resume", str(latest), "--no-progress"], ["--run-dir", str(run), *TINY]):  # resume, new run
            assert train.main(argv) == 2
            err = capsys.readouterr().err.strip()
            assert len(err.splitlines()) == 1 and "is in use" in err, err
            assert f"process {first.pid} (" in err and "warp_quad.train" in err
        first.send_signal(signal.SIGKILL)  # the OS releases a dead process's lock
        first.wait(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    check_not_in_use(run)
    iterations = _iterations(run)
    assert iterations == sorted(set(iterations))  # no iteration twice
    samples = (iterations[-1] + 1) * 8
    with warnings.catch_warnings():  # SIGKILL may have left a checkpoint's temporary file, removed with a warning
        warnings.simplefilter("ignore", UserWarning)
        newest = max(run.glob("checkpoints/iter_*.pt"))  # latest.pt lags it if the kill fell between the two saves
        assert train.main(["--resume", str(newest), "--max-samples", str(samples)]) == 0
    assert _iterations(run)[-1] == iterations[-1] + 1


def test_the_lock_is_held_by_one_holder_and_a_directory_it_made_is_removed_if_left_empty(tmp_path):
    run = tmp_path / "fresh"
    with hold_run_dir(run):
        assert (run / LOCK_FILE).read_text().startswith(f"{os.getpid()}\n")
        probe = subprocess.run(
            [
                sys.executable,
                "-c",
                f"import sys; from warp_quad.learn.run_dir import check_not_in_use; check_not_in_use({str(run)!r})",
            ],
            capture_output=True,
            text=True,
        )
        assert probe.returncode == 1 and "RunDirBusy" in probe.stderr and f"process {os.getpid()}" in probe.stderr
    assert not run.exists()
    run.mkdir()
    (run / "mine.txt").write_text("keep")
    with hold_run_dir(run):
        pass
    assert sorted(p.name for p in run.iterdir()) == [LOCK_FILE, "mine.txt"]
    assert issubclass(RunDirBusy, RunDirError)


@pytest.fixture(scope="module")
def four_iterations(tmp_path_factory):
    run = tmp_path_factory.mktemp("history") / "run"
    assert train.main(["--run-dir", str(run), *TINY, "--max-samples", "32", "learner.save_interval=1"]) == 0
    return run


def test_resuming_an_older_checkpoint_is_refused_with_both_ways_on(capsys, four_iterations, tmp_path):
    run = four_iterations
    before = _snapshot(run)
    older = run / "checkpoints" / "iter_000002.pt"
    assert train.main(["--resume", str(older), "--max-samples", "48"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is at iteration 2" in err and "gone on to iteration 4" in err
    assert f"--resume {run / 'checkpoints' / 'latest.pt'}`" in err and f"--resume {older} --run-dir NEW_DIR" in err
    assert _snapshot(run) == before and _iterations(run) == [1, 2, 3, 4]
    branch = tmp_path / "branch"  # the branch goes into a new directory, the run stays as it was
    assert train.main(["--resume", str(older), "--max-samples", "40", "--run-dir", str(branch), "--no-progress"]) == 0
    assert _iterations(branch) == [3, 4, 5] and _snapshot(run) == before
