"""GPU run used for docs/PERFORMANCE.md: CUDA tests, then the env benchmark. python tools/gpu_check.py OUT_DIR"""

import json
import subprocess
import sys
import time

import torch
import warp as wp

out = sys.argv[1] if len(sys.argv) > 1 else "."
print("device:", torch.cuda.get_device_name(0), flush=True)
rc = subprocess.call([sys.executable, "-m", "pytest", "tests/test_cuda.py", "-q", "-x"])
print("cuda tests rc", rc, flush=True)
from warp_quad import bench_env

t0 = time.time()
print(bench_env.format_header(), flush=True)
sizes = [int(s) for s in (sys.argv[2] if len(sys.argv) > 2 else "256,1024,4096,16384").split(",")]
rows = bench_env.run("cuda:0", sizes, steps=200)
json.dump({"device": torch.cuda.get_device_name(0), "warp": wp.__version__, "rows": rows}, open(f"{out}/bench_env.json", "w"), indent=1)
print("bench seconds", time.time() - t0)
