import os

import pytest
import warp as wp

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


os.environ.setdefault("MPLBACKEND", "Agg")
