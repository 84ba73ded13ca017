import importlib.util
import os
from pathlib import Path

from warp_quad.render.gl_backend import select_gl_backend

select_gl_backend()  # MuJoCo picks its OpenGL backend at import (test modules import newton, hence mujoco)

import pytest  # noqa: E402
import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_WARNING  # no per-module load lines


def cuda_available() -> bool:
    return wp.get_cuda_device_count() > 0


def pytest_collection_modifyitems(config, items):
    if cuda_available():
        return
    skip = pytest.mark.skip(reason="needs a CUDA device")
    for item in items:
        if "cuda" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def asset_path():
    from warp_quad.env.config import default_asset_path

    return str(default_asset_path())


@pytest.fixture(scope="session")
def load_tool():
    """tools/<name>.py loaded as a module (the tools are scripts, not a package)."""

    def load(name: str):
        path = Path(__file__).resolve().parents[1] / "tools" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load


os.environ.setdefault("MPLBACKEND", "Agg")
