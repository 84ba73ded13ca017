"""Atomic file output: write to a temporary file in the target's directory, then os.replace.

A reader never sees a half-written file, and a writer that fails leaves no partial output behind.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path


class OutputPathError(ValueError):
    """An output path cannot be written; the message names the path and the reason."""


def _first_existing_ancestor(path: Path) -> Path:
    ancestor = path.absolute()
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    return ancestor


def _check_writable(target: Path, ancestor: Path, what: str) -> None:
    """A file can be made in ``ancestor`` (tried: permissions alone say nothing for root or a read-only mount)."""
    if not ancestor.is_dir():
        raise OutputPathError(f"{what} {str(target)!r} cannot be created: {str(ancestor)!r} is a file, not a directory")
    try:
        tempfile.TemporaryFile(dir=ancestor).close()  # created and removed at once
    except OSError as error:
        raise OutputPathError(
            f"{what} {str(target)!r} cannot be created: directory {str(ancestor)!r} is not writable ({error.strerror})"
        ) from None


def check_output_file(path: str | os.PathLike, what: str = "output") -> Path:
    """Fail now, before any work, if ``path`` cannot become a file: it is a directory, a parent is a file, or the
    nearest existing directory cannot be written. Leaves nothing behind."""
    target = Path(path)
    if target.is_dir():
        raise OutputPathError(f"{what} {str(target)!r} is a directory; give a file name inside it")
    _check_writable(target, _first_existing_ancestor(target.parent), what)
    return target


def check_output_directory(path: str | os.PathLike, what: str = "output directory") -> Path:
    """Fail now if ``path`` cannot be (or become) a writable directory. Leaves nothing behind."""
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise OutputPathError(f"{what} {str(target)!r} is a file, expected a directory")
    _check_writable(target, _first_existing_ancestor(target), what)
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path`` with the same suffix; on success it replaces ``path``.

    For writers that want a file name (matplotlib, USD): the suffix is kept because they pick the
    format from it. On an exception the temporary file is removed and ``path`` is left untouched.
    """
    target = Path(path)
    if target.is_dir():
        raise IsADirectoryError(f"output path {str(target)!r} is a directory, expected a file name")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        # the pid in the name tells remove_orphaned_temp_files whether the writer still runs
        handle, temp_name = tempfile.mkstemp(
            prefix=f".{target.stem}.{os.getpid()}.", suffix=".tmp" + "".join(target.suffixes[-1:]), dir=target.parent
        )
    except OSError as error:  # name the user's path, not the temporary one
        raise OutputPathError(f"cannot write {str(target)!r}: {error.strerror}") from None
    os.close(handle)
    temp = Path(temp_name)
    try:
        try:
            yield temp
            if not temp.exists() or temp.stat().st_size == 0:
                raise RuntimeError(f"writing {str(target)!r}: the writer produced no data")
            os.chmod(temp, 0o666 & ~_umask())  # mkstemp makes 0600 files; outputs get the usual permissions
            os.replace(temp, target)
        except OSError as error:
            if error.filename is not None and Path(error.filename).name != temp.name:
                raise  # another file's error
            raise OutputPathError(f"cannot write {str(target)!r}: {error.strerror}") from None
    finally:
        if temp.exists():
            temp.unlink()


# .<stem>.<pid>.<random>.tmp<suffix> (atomic_path) and .<name>.<pid>.tmp (earlier versions)
_TEMP_NAME = re.compile(r"^\..+?\.(?P<pid>[0-9]+)\.(?:[A-Za-z0-9_]+\.tmp(?:\.[^.]+)?|tmp)$")


def remove_orphaned_temp_files(directory: str | os.PathLike) -> list[Path]:
    """Delete the temporary files of atomic writes whose process no longer runs (killed by SIGKILL mid-write)."""
    directory = Path(directory)
    removed = []
    if not directory.is_dir():
        return removed
    for temp in directory.glob(".*tmp*"):
        match = _TEMP_NAME.match(temp.name)
        if match and temp.is_file() and not _process_alive(int(match["pid"])):
            temp.unlink(missing_ok=True)
            removed.append(temp)
    return removed


def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):  # another user's live process / not a pid at all: leave the file
        return True
    return True


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    with atomic_path(path) as temp:
        with open(temp, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
    return Path(path)


def copy_file_atomic(source: str | os.PathLike, path: str | os.PathLike) -> Path:
    """`path` becomes a copy of the file `source`, atomically."""
    with atomic_path(path) as temp:
        shutil.copyfile(source, temp)
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | os.PathLike, obj) -> Path:
    # allow_nan=False: NaN is not JSON; a NaN metric is a bug upstream and must not be written silently.
    return write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=False, allow_nan=False) + "\n")
