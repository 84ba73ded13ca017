"""Where a result came from: the code revision and the device, recorded in every JSON the commands write."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path

import torch

_REPO = Path(__file__).resolve().parent.parent
REVISION_VARIABLE = "WARP_QUAD_REVISION"
"""When set, the revision every record names: for code run from a copy whose git metadata is missing or stale (a
GPU lease's snapshot, a container); `git describe --always --dirty` of the source it was copied from."""


def _named_revision() -> str | None:
    return os.environ.get(REVISION_VARIABLE) or None  # an empty variable names nothing


def git_revision(directory: str | os.PathLike | None = None) -> str:
    """`git describe --always --dirty` of the repository holding this package ($WARP_QUAD_REVISION when set), or
    "unknown" outside git."""
    if named := _named_revision():
        return named
    directory = Path(directory) if directory is not None else Path(__file__).resolve().parent
    try:
        result = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=12"],
            cwd=directory,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return result.stdout.strip() or "unknown"


def git_commit() -> dict:
    """Full commit hash and whether tracked files under warp_quad/ differ from it (None, None outside git; the
    abbreviated revision of $WARP_QUAD_REVISION when set)."""
    if named := _named_revision():
        return {"revision": named.removesuffix("-dirty"), "dirty": named.endswith("-dirty")}
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=_REPO, capture_output=True, text=True, check=True)
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", "warp_quad"],
            cwd=_REPO,
            capture_output=True,
            text=True,
            check=True,
        )
        return {"revision": rev.stdout.strip(), "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.CalledProcessError):
        return {"revision": None, "dirty": None}


def device_name(device: str) -> str:
    """The GPU's name for cuda devices, the CPU model for "cpu"."""
    if device.startswith("cuda"):
        return torch.cuda.get_device_name(torch.device(device))
    cpuinfo = Path("/proc/cpuinfo")
    lines = cpuinfo.read_text().splitlines() if cpuinfo.is_file() else []
    names = [line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")]
    return names[0] if names else (platform.processor() or platform.machine())
