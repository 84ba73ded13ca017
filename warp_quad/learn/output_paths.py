"""Which paths a command may read as an input of a kind and write as an output, checked before any work: never a
run directory's own files (`learn.run_dir`: only train writes them), the command's input, a checkpoint, or a file
of another kind; an existing file of the same kind only with --overwrite. The commands reach these through
warp_quad.cli; the evaluation, USD and playback layers that check their own outputs import them from here."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from warp_quad.learn.run_dir import run_of_file
from warp_quad.utils.atomic_io import OutputPathError, check_output_directory, check_output_file
from warp_quad.utils.file_kinds import (
    CHECKPOINT_KINDS,
    EVALUATION_JSON,
    SIM2SIM_JSON,
    USD_STAGE,
    VIDEO,
    file_kind,
    with_article,
)

SUFFIX_LABELS = {USD_STAGE: "USD", VIDEO: "video", EVALUATION_JSON: "JSON", SIM2SIM_JSON: "JSON"}


class InputKindError(ValueError):
    """An input file is of another kind than the flag needs; the message names both."""


# --------------------------------------------------------------------------------------------------- inputs


def check_input(path: str | os.PathLike | None, flag: str, accepted: Iterable[str], needs: str) -> None:
    """Refuse a file that is recognisably of another kind than ``accepted`` ("--resume 'e.json' is an evaluation
    JSON; --resume needs a training checkpoint"). Files of no known kind are left to their reader's own checks."""
    if path is None:
        return
    kind = file_kind(path)
    if kind is not None and kind not in tuple(accepted):
        raise InputKindError(f"{flag} {str(path)!r} is {with_article(kind)}; {flag} needs {needs}")


# -------------------------------------------------------------------------------------------------- outputs


def _same_file(a: Path, b: str | os.PathLike) -> bool:
    try:
        return a.exists() and Path(b).exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_output(
    path: str | os.PathLike,
    flag: str,
    *,
    writes: str | None,
    suffixes: tuple[str, ...] = (),
    overwrite: bool = False,
    inputs: Iterable[str | os.PathLike | None] = (),
) -> Path:
    """Refuse, before any work, an output path that cannot or must not be written; return it as a Path.

    Refused always: a folder, a path below a file, a place that cannot be written, a suffix outside ``suffixes``,
    one of ``inputs``, a run directory's own files (config.yaml, metrics.csv, checkpoints/...), a checkpoint, and
    an existing file of another kind than ``writes``. Refused unless ``overwrite``: any other existing file.
    """
    target = check_output_file(path, flag)
    name = str(path)
    for source in inputs:
        if source is not None and (_same_file(target, source) or target.absolute() == Path(source).absolute()):
            raise OutputPathError(
                f"{flag} {name!r} is this command's input; it is never written over "
                "(--overwrite or not): give another path"
            )
    run = run_of_file(target)
    if run is not None:
        raise OutputPathError(
            f"{flag} {name!r} is one of the files of the run directory {str(run)!r}, which no "
            "command but train writes (--overwrite or not): give a path outside it, or in its eval/"
        )
    if suffixes and target.suffix.lower() not in suffixes:
        label = SUFFIX_LABELS.get(writes, "output")
        raise OutputPathError(
            f"{flag} {name!r}: unknown {label} extension {target.suffix or '(none)'!r}; use {' or '.join(suffixes)}"
        )
    if target.exists() or target.is_symlink():
        kind = file_kind(target)
        if kind is not None and (kind in CHECKPOINT_KINDS or kind != writes):
            wrote = f" and this command writes {with_article(writes)}" if writes else ""
            raise OutputPathError(
                f"{flag} {name!r} is {with_article(kind)}{wrote}; a file of another kind is never "
                "replaced (--overwrite or not): give another path"
            )
        if not overwrite:
            raise OutputPathError(f"{flag} {name!r} exists; pass --overwrite to replace it, or give another path")
    return target


def check_output_dir(path: str | os.PathLike, flag: str, names: dict[str, str | None], *, overwrite: bool) -> Path:
    """A directory the command writes the files ``names`` (file name -> kind) into: each checked as check_output."""
    directory = check_output_directory(path, flag)
    for name, kind in names.items():
        check_output(directory / name, flag, writes=kind, overwrite=overwrite)
    return directory
