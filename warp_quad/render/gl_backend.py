"""Pick MuJoCo's OpenGL backend before mujoco is imported: EGL where an NVIDIA GPU is present, else OSMesa (CPU)."""

from __future__ import annotations

import ctypes.util
import os
import sys
from pathlib import Path


def select_gl_backend() -> str:
    """Set MUJOCO_GL unless the user did; returns the backend in force."""
    if "MUJOCO_GL" not in os.environ:
        if "mujoco" in sys.modules:  # too late to choose: MuJoCo took the default (GLFW) at import
            return os.environ.get("MUJOCO_GL", "glfw")
        os.environ["MUJOCO_GL"] = "egl" if Path("/dev/nvidia0").exists() else "osmesa"
    return os.environ["MUJOCO_GL"]


def renderer_unavailable_reason() -> str | None:
    """Why mujoco.Renderer cannot work here (one line naming the fix), or None."""
    backend = os.environ.get("MUJOCO_GL", "glfw")
    if backend == "osmesa" and ctypes.util.find_library("OSMesa") is None:
        return "MUJOCO_GL=osmesa but libOSMesa is not installed (Debian/Ubuntu: apt-get install libosmesa6)"
    if backend == "egl" and ctypes.util.find_library("EGL") is None:
        return "MUJOCO_GL=egl but libEGL is not installed (Debian/Ubuntu: apt-get install libegl1)"
    if backend not in ("osmesa", "egl") and not os.environ.get("DISPLAY"):
        return f"MUJOCO_GL={backend} needs a display; set MUJOCO_GL=osmesa (CPU) or MUJOCO_GL=egl (GPU)"
    return None
