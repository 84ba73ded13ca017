"""Warp's module-load log (a `Module ... load on device` line per kernel module, about 60 for a first
environment) stays off the console, for the commands and for the Python API alike.

Set the environment variable WARP_QUAD_WARP_LOG=1 to keep Warp's own log level and see the lines again.
"""

from __future__ import annotations

import os

import warp as wp

SHOW_LOG_VARIABLE = "WARP_QUAD_WARP_LOG"


def quiet_warp_module_log() -> None:
    """Raise Warp's log level to warnings, unless WARP_QUAD_WARP_LOG asks for Warp's own log."""
    if os.environ.get(SHOW_LOG_VARIABLE, "").strip() not in ("", "0"):
        return
    wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)
