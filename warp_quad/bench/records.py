"""What every `bench` record starts with, and where it goes when no --out is given."""

from __future__ import annotations

import datetime
from pathlib import Path

import newton
import torch
import warp as wp

from warp_quad.utils.provenance import device_name, git_commit


def record_header(device: str) -> dict:
    """When, on which device, with which library versions and which code a benchmark ran."""
    return {
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "device": device,
        "device_name": device_name(device),
        "warp_version": wp.__version__,
        "newton_version": newton.__version__,
        "torch_version": torch.__version__,
        "git": git_commit(),
    }


def record_path(out: str | None, kind: str, device: str) -> Path:
    """--out when given, else runs/bench/<kind>_<device>.json (cuda:0 -> cuda0)."""
    return Path(out) if out else Path("runs") / "bench" / f"{kind}_{device.replace(':', '')}.json"
