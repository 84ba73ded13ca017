"""Pick MuJoCo's OpenGL backend before mujoco is imported: EGL where an NVIDIA GPU is present, else OSMesa (CPU).

`import mujoco` loads the chosen backend's GL context, and a backend whose library is present but cannot start
(an EGL without a usable display, a broken PyOpenGL) raises there, taking the simulator down with the renderer.
So a backend is chosen only after a child process has imported mujoco with it; when none works, MuJoCo's
rendering is switched off (MUJOCO_GL=disable) and physics still runs.
"""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys
from pathlib import Path

BACKEND_LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa"}
DISABLED = ("disable", "disabled", "off", "false", "0")


def select_gl_backend() -> str:
    """Set MUJOCO_GL unless the user did; returns the backend in force."""
    if "MUJOCO_GL" not in os.environ:
        if "mujoco" in sys.modules:  # too late to choose: MuJoCo took the default (GLFW) at import
            return os.environ.get("MUJOCO_GL", "glfw")
        candidates = ("egl", "osmesa") if Path("/dev/nvidia0").exists() else ("osmesa",)
        os.environ["MUJOCO_GL"] = next((b for b in candidates if backend_loads(b)), "disable")
    return os.environ["MUJOCO_GL"]


def backend_loads(backend: str) -> bool:
    """Whether `import mujoco` succeeds in a child process with MUJOCO_GL=backend (library present and starting)."""
    if ctypes.util.find_library(BACKEND_LIBRARIES[backend]) is None:
        return False
    env = {**os.environ, "MUJOCO_GL": backend}
    try:
        probe = subprocess.run(
            [sys.executable, "-c", "import mujoco"], env=env, capture_output=True, timeout=120, check=False
        )
    except subprocess.TimeoutExpired:  # a GL driver that hangs at start is one that does not start
        return False
    return probe.returncode == 0


def renderer_unavailable_reason() -> str | None:
    """Why mujoco.Renderer cannot work here (one line naming the fix), or None."""
    backend = os.environ.get("MUJOCO_GL", "glfw").lower()
    if backend in DISABLED:
        return "no OpenGL backend starts here (tried EGL, OSMesa): install libosmesa6 or libegl1, or set MUJOCO_GL"
    if backend == "osmesa" and ctypes.util.find_library(BACKEND_LIBRARIES["osmesa"]) is None:
        return "MUJOCO_GL=osmesa but libOSMesa is not installed (Debian/Ubuntu: apt-get install libosmesa6)"
    if backend == "egl" and ctypes.util.find_library(BACKEND_LIBRARIES["egl"]) is None:
        return "MUJOCO_GL=egl but libEGL is not installed (Debian/Ubuntu: apt-get install libegl1)"
    if backend not in BACKEND_LIBRARIES and not os.environ.get("DISPLAY"):
        return f"MUJOCO_GL={backend} needs a display; set MUJOCO_GL=osmesa (CPU) or MUJOCO_GL=egl (GPU)"
    return None
