"""Which directory a training run may write into: a run is never overwritten or spliced into another one.

A new run needs a directory that does not exist yet, is empty, or holds no run files. A resumed run continues
in the run directory its checkpoint came from (`<run>/checkpoints/<name>.pt`), or in a new or empty directory.
Both are checked before any work, and again by the Runner before it opens its logs.
"""

from __future__ import annotations

import os
from pathlib import Path

from warp_quad.utils.config import ConfigError
from warp_quad.utils.atomic_io import OutputPathError, check_output_directory

# what a run writes at the top of its directory (see warp_quad.learn.runner)
RUN_FILES = ("config.yaml", "run_info.yaml", "metrics.csv")
TRAIN_COMMAND = "python -m warp_quad.train"


class RunDirError(ConfigError):
    """A run directory cannot receive this run; the message says what to do instead."""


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
