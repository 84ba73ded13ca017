"""Which directory a training run may write into: a run is never overwritten, rolled back or spliced into another.

A new run needs a directory that does not exist yet, is empty, or holds no run files. A resumed run continues
in the run directory its checkpoint came from (`<run>/checkpoints/<name>.pt`), or in a new or empty directory;
an older checkpoint of a run whose later checkpoints exist may only branch into a new directory. All of this is
checked before any work, and again by the Runner before it opens its logs. While a process trains into a
directory it holds an OS lock on `<run>/.train.lock` (`hold_run_dir`); no other process can train into it then.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from warp_quad.utils.atomic_io import OutputPathError, check_output_directory
from warp_quad.utils.config import ConfigError

# what a run writes at the top of its directory (see warp_quad.learn.runner)
RUN_FILES = ("config.yaml", "run_info.yaml", "metrics.csv")
LOCK_FILE = ".train.lock"
LOCK_TRIES = 10  # 0.2 s
TRAIN_COMMAND = "python -m warp_quad.train"
_ITER_NAME = re.compile(r"^iter_(\d+)\.pt$")


class RunDirError(ConfigError):
    """A run directory cannot receive this run; the message says what to do instead."""


class RunDirBusy(RunDirError):
    """Another process trains into the run directory now."""


def run_contents(directory: str | os.PathLike) -> list[str]:
    """The run files and folders ``directory`` holds (empty for a missing, empty or unrelated directory)."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    found = [name for name in RUN_FILES if (directory / name).exists()]
    checkpoints = directory / "checkpoints"
    if checkpoints.is_dir() and any(checkpoints.glob("*.pt")):
        found.append("checkpoints/")
    if any(directory.glob("events.out.tfevents.*")):
        found.append("TensorBoard events")
    return found


def checkpoint_run_dir(checkpoint: str | os.PathLike) -> Path | None:
    """The run directory a checkpoint belongs to (`<run>/checkpoints/x.pt` -> `<run>`), None elsewhere."""
    checkpoint = Path(checkpoint)
    return checkpoint.parent.parent if checkpoint.parent.name == "checkpoints" else None


def _same_directory(a: Path, b: Path) -> bool:
    return a.resolve() == b.resolve()


def check_run_dir(run_dir: str | os.PathLike, resumed_from: str | os.PathLike | None = None) -> Path:
    """Raise RunDirError unless ``run_dir`` may receive this run (a new one, or one continued from ``resumed_from``).

    Creates nothing, so a refused run leaves no trace.
    """
    run_dir = Path(run_dir)
    try:
        check_output_directory(run_dir, "run directory")
    except OutputPathError as error:
        raise RunDirError(str(error)) from None
    contents = run_contents(run_dir)
    if not contents:
        return run_dir
    own_run = checkpoint_run_dir(resumed_from) if resumed_from is not None else None
    if own_run is not None and _same_directory(own_run, run_dir):
        return run_dir
    held = ", ".join(contents)
    if resumed_from is None:
        raise RunDirError(
            f"run directory {str(run_dir)!r} already holds a run ({held}); continue it with "
            f"`{TRAIN_COMMAND} --resume {run_dir / 'checkpoints' / 'latest.pt'}`, or start a new run with "
            "--run-dir NEW_DIR (or another --seed)"
        )
    raise RunDirError(
        f"run directory {str(run_dir)!r} holds another run ({held}); continuing {str(resumed_from)!r} there would "
        "mix the two runs' metrics and checkpoints; pass --run-dir NEW_DIR (a new or empty directory)"
    )


def run_of_file(path: str | os.PathLike) -> Path | None:
    """The run directory ``path`` belongs to as one of the run's own files (config.yaml, run_info.yaml,
    metrics.csv, TensorBoard events, the lock, anything in checkpoints/), whether it exists yet or not; else None."""
    path = Path(path).absolute()
    if path.parent.name == "checkpoints" and run_contents(path.parent.parent):
        return path.parent.parent
    own = path.name in RUN_FILES or path.name == LOCK_FILE or path.name.startswith("events.out.tfevents.")
    return path.parent if own and (run_contents(path.parent) or path.name == LOCK_FILE) else None


def _checkpoint_iteration(path: Path) -> int | None:
    import torch  # only here: the rest of this module is needed by commands that never load torch files

    try:
        payload = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
        return int(payload["iteration"])
    except Exception:  # a damaged or foreign file says nothing about the run's history
        return None


def newest_checkpoint(run_dir: str | os.PathLike) -> tuple[Path, int] | None:
    """(path, iteration) of the run's latest checkpoint: the highest iter_NNNNNN.pt, or latest.pt when it is later."""
    checkpoints = Path(run_dir) / "checkpoints"
    found = [(p, int(m[1])) for p in checkpoints.glob("iter_*.pt") if (m := _ITER_NAME.match(p.name))]
    latest = checkpoints / "latest.pt"
    if latest.is_file() and (iteration := _checkpoint_iteration(latest)) is not None:
        found.append((latest, iteration))
    return max(found, key=lambda item: (item[1], item[0].name == "latest.pt")) if found else None


def check_resume_point(run_dir: str | os.PathLike, checkpoint: str | os.PathLike, iteration: int) -> None:
    """Refuse to continue ``checkpoint`` (at ``iteration``) in ``run_dir`` when the run has later checkpoints:
    that would delete its later metrics rows and overwrite its later checkpoints. Says how to go on instead."""
    run_dir = Path(run_dir)
    newest = newest_checkpoint(run_dir)
    if newest is None or newest[1] <= iteration:
        return
    latest = run_dir / "checkpoints" / "latest.pt"
    later = latest if newest[0] == latest or not latest.is_file() else newest[0]
    raise RunDirError(
        f"checkpoint {str(checkpoint)!r} is at iteration {iteration}, but its run {str(run_dir)!r} has gone on to "
        f"iteration {newest[1]} ({newest[0]}); resuming it there would delete the later metrics rows and checkpoints. "
        f"Continue the run with `{TRAIN_COMMAND} --resume {later}`, or branch from iteration {iteration} into a new "
        f"directory with `{TRAIN_COMMAND} --resume {checkpoint} --run-dir NEW_DIR`"
    )


def _holder(lock_path: Path) -> str:
    """Who holds a lock, from what its holder wrote into the file: "process 123 (python -m warp_quad.train ...)"."""
    try:
        pid, _, command = lock_path.read_text(encoding="utf-8").partition("\n")
    except (OSError, UnicodeDecodeError):
        return "another process"
    pid, command = pid.strip(), command.strip()
    if not pid:
        return "another process"
    return f"process {pid}" + (f" ({command})" if command else "")


def _busy(lock_path: Path) -> RunDirBusy:
    return RunDirBusy(
        f"run directory {str(lock_path.parent)!r} is in use: {_holder(lock_path)} is training into it; "
        "wait until it ends, or train into another --run-dir"
    )


def _flock(fd: int, operation: int) -> bool:
    """flock without blocking, retried for a moment (a probe of check_not_in_use holds it for microseconds)."""
    for _ in range(LOCK_TRIES):
        try:
            fcntl.flock(fd, operation | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            time.sleep(0.02)
    return False


def check_not_in_use(run_dir: str | os.PathLike) -> None:
    """RunDirBusy if a process trains into ``run_dir`` now (it holds the lock). Creates nothing. Not for the
    holder itself: a second descriptor of the lock conflicts with its own."""
    lock_path = Path(run_dir) / LOCK_FILE
    try:
        fd = os.open(lock_path, os.O_RDONLY)
    except OSError:  # no lock file: nobody trains here
        return
    try:
        if not _flock(fd, fcntl.LOCK_SH):
            raise _busy(lock_path)
    finally:
        os.close(fd)  # releases the probe


def _lock(lock_path: Path) -> int:
    """A descriptor of ``lock_path`` holding its exclusive flock; RunDirBusy if another process holds it."""
    while True:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        if not _flock(fd, fcntl.LOCK_EX):
            os.close(fd)
            raise _busy(lock_path)
        try:
            same = os.fstat(fd).st_ino == os.stat(lock_path).st_ino
        except FileNotFoundError:
            same = False
        if same:  # not a file that its last holder removed after we opened it
            return fd
        os.close(fd)


@contextlib.contextmanager
def hold_run_dir(run_dir: str | os.PathLike) -> Iterator[Path]:
    """Hold ``run_dir``'s lock (creating the directory) for the block; the OS releases it if the process dies.

    The lock file keeps the holder's pid and command line, for the message another process gets. A directory this
    call created is removed again if nothing but the lock was written into it.
    """
    run_dir = Path(run_dir)
    created = not run_dir.exists()
    run_dir.mkdir(parents=True, exist_ok=True)
    lock_path = run_dir / LOCK_FILE
    try:
        fd = _lock(lock_path)
    except OSError as error:
        raise RunDirError(f"run directory {str(run_dir)!r} cannot be locked: {error.strerror}") from None
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n{' '.join(sys.argv)[:400]}\n".encode("utf-8", "replace"))
        yield run_dir
    finally:
        os.ftruncate(fd, 0)
        if created and [p.name for p in run_dir.iterdir()] == [LOCK_FILE]:
            lock_path.unlink(missing_ok=True)
            run_dir.rmdir()
        os.close(fd)
