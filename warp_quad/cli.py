"""What every command shares: the `--device`, `--seed`, output and `--overwrite` flags (the first three declared in
warp_quad.utils.cli_args, which the bench subcommands use too), output and input checks made before any work, and
one error wrapper around `main`.

    @command(PROG, CheckpointError)
    def main(argv=None) -> int:
        args = build_parser().parse_args(argv)          # a parser with add_overwrite_flag(parser)
        check_input(args.checkpoint, "--checkpoint", POLICY_INPUTS, "a training checkpoint or an exported policy")
        out = check_output(args.out, "--out", writes=EVALUATION_JSON, suffixes=(".json",),
                           overwrite=args.overwrite, inputs=[args.checkpoint])
        ...

The wrapper turns the known errors (a config, a path, a file of the wrong kind, a size that cannot fit, the
command's own error types) into one line on stderr and exit status 2, and Ctrl-C / SIGTERM into one line and
exit status 130 / 143; outputs are written atomically, so an interrupted command leaves none.
"""

from __future__ import annotations

import argparse
import functools
import os
import signal
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from warp_quad.learn.run_dir import run_of_file
from warp_quad.utils.atomic_io import OutputPathError, check_output_directory, check_output_file
from warp_quad.utils.cli_args import (  # noqa: F401  (the commands' flags, declared once)
    add_device_argument,
    add_output_argument,
    add_seed_argument,
    device_arg,
)
from warp_quad.utils.config import ConfigError
from warp_quad.utils.file_kinds import (
    CHECKPOINT_KINDS,
    EVALUATION_JSON,
    SIM2SIM_JSON,
    USD_STAGE,
    VIDEO,
    file_kind,
    with_article,
)

EXIT_ERROR = 2
EXIT_SIGNAL = {signal.SIGINT: 128 + signal.SIGINT, signal.SIGTERM: 128 + signal.SIGTERM}
KNOWN_ERRORS = (ConfigError, OutputPathError, FileNotFoundError, ValueError, OSError)
SUFFIX_LABELS = {USD_STAGE: "USD", VIDEO: "video", EVALUATION_JSON: "JSON", SIM2SIM_JSON: "JSON"}


class InputKindError(ValueError):
    """An input file is of another kind than the flag needs; the message names both."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that atomic writers remove their temporary files."""


def add_overwrite_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing output file (never a checkpoint, the input, a file of another "
        "kind, or a run directory's own files)",
    )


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


# ----------------------------------------------------------------------------------------------- the wrapper


def _raise_terminated(signum, frame):
    raise Terminated


def command(prog: str, *errors: type[BaseException]) -> Callable[[Callable[..., int]], Callable[..., int]]:
    """Wrap a command's ``main(argv) -> int``: known errors (KNOWN_ERRORS and ``errors``) become one line
    `PROG: error: ...` on stderr and exit status 2; Ctrl-C and SIGTERM one line and 130 / 143."""
    known = KNOWN_ERRORS + tuple(errors)

    def decorate(main: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(main)
        def wrapped(argv: list[str] | None = None) -> int:
            try:
                previous = signal.signal(signal.SIGTERM, _raise_terminated)
            except ValueError:  # not the main thread: leave signals alone
                previous = None
            try:
                return main(argv)
            except known as error:
                print(f"{prog}: error: {one_line(error)}", file=sys.stderr)
                return EXIT_ERROR
            except KeyboardInterrupt as stop:
                sig = signal.SIGTERM if isinstance(stop, Terminated) else signal.SIGINT
                print(f"\n{prog}: stopped by {sig.name}; no output was written", file=sys.stderr)
                return EXIT_SIGNAL[sig]
            finally:
                if previous is not None:
                    signal.signal(signal.SIGTERM, previous)

        return wrapped

    return decorate


def one_line(error: BaseException) -> str:
    """An error's message on one line (an OSError as "strerror: path")."""
    if isinstance(error, OSError) and error.strerror:  # built by the OS: errno, strerror, filename
        text = f"{error.strerror}: {error.filename}" if error.filename else error.strerror
    else:
        text = str(error)
    return " ".join(text.split())
