"""Running from a source checkout without `pip install` (PYTHONPATH=checkout, as on the GPU machine) finds the asset."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# drop setuptools' editable-install finder, so that warp_quad is imported from the checkout alone
SCRIPT = """
import sys
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in type(f).__module__.lower()]
import warp_quad
from warp_quad.env.config import default_asset_path
path = default_asset_path()
assert path.is_file(), path
print(path)
"""


def test_asset_is_found_from_a_source_checkout_without_install():
    result = subprocess.run([sys.executable, "-c", SCRIPT], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert Path(result.stdout.strip().splitlines()[-1]) == REPO / "assets" / "anymal_c.xml"
