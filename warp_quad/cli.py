"""What every command shares: the `--device`, `--seed`, output and `--overwrite` flags (declared in
warp_quad.utils.cli_args, which the bench subcommands use too), output and input checks made before any work
(warp_quad.learn.output_paths, which the library layers below the commands use too), and one error wrapper around
`main`.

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

import functools
import signal
import sys
from collections.abc import Callable

from warp_quad.learn.output_paths import (  # noqa: F401  (the checks every command makes, for the commands)
    InputKindError,
    check_input,
    check_output,
    check_output_dir,
)
from warp_quad.utils.atomic_io import OutputPathError
from warp_quad.utils.cli_args import (  # noqa: F401  (the commands' flags, declared once)
    add_device_argument,
    add_output_argument,
    add_overwrite_flag,
    add_seed_argument,
    device_arg,
)
from warp_quad.utils.config import ConfigError

EXIT_ERROR = 2
EXIT_SIGNAL = {signal.SIGINT: 128 + signal.SIGINT, signal.SIGTERM: 128 + signal.SIGTERM}
KNOWN_ERRORS = (ConfigError, OutputPathError, FileNotFoundError, ValueError, OSError)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that atomic writers remove their temporary files."""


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
