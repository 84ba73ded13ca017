"""argparse value types shared by the command-line modules (each error names the value and what is allowed), and the
one declaration of the flags every command has: --device, --seed and the output flags."""

from __future__ import annotations

import argparse
import math
import re

import torch

from warp_quad.utils.config import ConfigError
from warp_quad.utils.devices import DEVICE_FORMAT, canonical_device

MAX_COUNT = 2**63  # counts are stored in int64 tensors and checkpoints


def _count(text: str) -> int:
    """Integer with optional k/M/G suffix or scientific notation: 2000, 2e6, 1.5M."""
    match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgG]?)\s*", text)
    if not match:
        raise ValueError(text)
    value = float(match.group(1)) * {"": 1, "k": 1e3, "m": 1e6, "g": 1e9}[match.group(2).lower()]
    if not math.isfinite(value) or value >= MAX_COUNT or value != int(value):  # 1e400 is inf
        raise ValueError(text)
    return int(value)


def positive_count(text: str) -> int:
    """A positive integer, also written 2e6 or 1.5M."""
    try:
        value = _count(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be a positive integer below 2**63 (e.g. 64, 2e6, 1.5M), got {text!r}"
        ) from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def _number(parse, accept, what: str, invalid: str | None = None):
    """An argparse type: `parse(text)`, refused with "must be <what>" unless `accept(value)`."""

    def convert(text: str):
        try:
            value = parse(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {invalid or what}, got {text!r}") from None
        if not accept(value):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value

    return convert


positive_int = _number(int, lambda v: v >= 1, "a positive integer")
nonnegative_int = _number(int, lambda v: v >= 0, "a non-negative integer")
positive_float = _number(float, lambda v: math.isfinite(v) and v > 0, "a positive number")
nonnegative_seconds = _number(float, lambda v: math.isfinite(v) and v >= 0, "a time >= 0 s", invalid="a number")
finite_float = _number(float, math.isfinite, "a finite number", invalid="a number")  # neither NaN nor infinite


def default_device() -> str:
    """cuda:0 where torch sees a GPU, else cpu: the default of every command's --device."""
    return "cuda:0" if torch.cuda.is_available() else "cpu"


DEVICE_HELP = "cpu or cuda:N (default: cuda:0 if available, else cpu)"


def device_arg(text: str) -> str:
    """A device name of the right format (whether torch and Warp see it is checked later, by check_device)."""
    try:
        canonical_device(text)
    except ConfigError:
        raise argparse.ArgumentTypeError(f"must be {DEVICE_FORMAT}, got {text!r}") from None
    return text


def add_device_argument(parser: argparse.ArgumentParser, help: str = DEVICE_HELP, **kwargs) -> None:
    """The one --device flag of the commands and bench subcommands (``kwargs``: a default, a type)."""
    parser.add_argument("--device", help=help, **kwargs)


def add_seed_argument(
    parser: argparse.ArgumentParser, help: str = "seed (default 0)", *, default: int | None = 0, type=nonnegative_int
) -> None:
    """The one --seed flag of the commands and bench subcommands."""
    parser.add_argument("--seed", type=type, default=default, help=help)


def add_output_argument(parser: argparse.ArgumentParser, help: str, *, flag: str = "--out", **kwargs) -> None:
    """An output flag (--out FILE, --video FILE, --out DIR); ``kwargs``: metavar, default, required."""
    parser.add_argument(flag, help=help, **kwargs)


def add_overwrite_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing output file (never a checkpoint, the input, a file of another "
        "kind, or a run directory's own files)",
    )
