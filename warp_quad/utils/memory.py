"""Whether an estimated size fits in a device's memory, asked before anything is allocated."""

from __future__ import annotations

import contextlib
import os

from warp_quad.utils.config import ConfigError

MEMORY_SHARE = 0.9  # of the available memory an estimate may take


class SizeError(ConfigError):
    """A requested size cannot fit in memory; the message gives the estimate and what is available."""


def available_bytes(device: str) -> int:
    """Free memory of a CUDA device, or the host's available memory (MemAvailable; free pages elsewhere)."""
    if str(device).startswith("cuda"):
        import torch

        return int(torch.cuda.mem_get_info(torch.device(device))[0])
    with contextlib.suppress(OSError):  # no /proc (not Linux): the page counts below
        with open("/proc/meminfo", encoding="ascii") as info:
            for line in info:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def human_bytes(count: float) -> str:
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if count >= size:
            return f"{count / size:.1f} {unit}"
    return f"{int(count)} B"


def check_fits(what: str, need: dict[str, int], advice: str, available: dict[str, int] | None = None) -> None:
    """Raise SizeError if ``need`` (bytes per device; "cpu" is the host) exceeds what the devices have available.

    ``what`` names the request ("--num-envs 100000000 (100000000 worlds)"), ``advice`` what to lower.
    """
    for device, size in need.items():
        if size <= 0:
            continue
        free = available[device] if available and device in available else available_bytes(device)
        if size > MEMORY_SHARE * free:
            place = "the host" if device == "cpu" else device
            raise SizeError(
                f"{what} needs about {human_bytes(size)} of memory on {place} (estimate), but "
                f"{human_bytes(free)} is available; {advice}"
            )
