"""argparse value types shared by the command-line modules; each error names the value and what is allowed."""

from __future__ import annotations

import argparse
import math
import re

import torch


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
            f"must be a positive integer below 2**63 (e.g. 64, 2e6, 1.5M), got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def nonnegative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def finite_float(text: str) -> float:
    """A number that is neither NaN nor infinite."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def default_device() -> str:
    """cuda:0 where torch sees a GPU, else cpu: the default of every command's --device."""
    return "cuda:0" if torch.cuda.is_available() else "cpu"

