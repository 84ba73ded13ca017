"""The OpenGL backend choice: a GL library that is present but cannot start must not take `import mujoco` down."""

import ctypes.util
import sys

import pytest

from warp_quad.render import gl_backend


@pytest.fixture
def broken_pyopengl(tmp_path, monkeypatch):
    """A PyOpenGL whose import raises, as on a GPU machine whose EGL cannot start (not an ImportError)."""
    package = tmp_path / "OpenGL"
    package.mkdir()
    (package / "__init__.py").write_text("raise RuntimeError('EGL cannot start')\n")
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is None, reason="libOSMesa is not installed")
def test_a_working_backend_is_reported_as_loading():
    assert gl_backend.backend_loads("osmesa")


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is None, reason="libOSMesa is not installed")
def test_a_backend_whose_gl_import_raises_is_not_chosen(broken_pyopengl):
    assert not gl_backend.backend_loads("osmesa")


def test_a_missing_library_is_not_probed(monkeypatch):
    monkeypatch.setattr(gl_backend.ctypes.util, "find_library", lambda name: None)
    monkeypatch.setattr(gl_backend.subprocess, "run", lambda *a, **k: pytest.fail("probed a backend with no library"))
    assert not gl_backend.backend_loads("egl")


def test_a_backend_whose_start_hangs_is_not_chosen(monkeypatch):
    monkeypatch.setattr(gl_backend.ctypes.util, "find_library", lambda name: "libEGL.so.1")

    def hang(command, **kwargs):
        raise gl_backend.subprocess.TimeoutExpired(command, kwargs["timeout"])

    monkeypatch.setattr(gl_backend.subprocess, "run", hang)
    assert not gl_backend.backend_loads("egl")


def test_rendering_is_switched_off_when_no_backend_starts(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delitem(sys.modules, "mujoco", raising=False)
    monkeypatch.setattr(gl_backend, "backend_loads", lambda backend: False)
    assert gl_backend.select_gl_backend() == "disable"
    assert "no OpenGL backend starts" in gl_backend.renderer_unavailable_reason()


def test_the_first_backend_that_starts_is_chosen_and_the_users_choice_kept(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delitem(sys.modules, "mujoco", raising=False)
    monkeypatch.setattr(gl_backend.Path, "exists", lambda self: True)  # as if /dev/nvidia0 were there
    monkeypatch.setattr(gl_backend, "backend_loads", lambda backend: backend == "osmesa")
    assert gl_backend.select_gl_backend() == "osmesa"
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    assert gl_backend.select_gl_backend() == "glfw"
