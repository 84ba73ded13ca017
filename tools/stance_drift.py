"""Does the standing robot stay put? Zero joint offsets for most of an episode, trunk height and joint drift.

    python tools/stance_drift.py [--env sim.impratio=1 ...] [--seconds 19.9] [--worlds 4] [--randomize]
                                 [--device cpu] [--out FILE]

The robot holds its default pose (action.mode=offsets, all offsets zero) under the env's physics, changed by
--env KEY=VALUE items (env config keys, e.g. sim.cone=pyramidal). A friction model that lets the feet slip shows as
a trunk that sinks and joints that drift from where they were after the first second (docs/ENVIRONMENT.md,
"Physics settings"). Prints one row per checkpoint time and writes them to --out as JSON (never over a file).
Randomisation is off unless --randomize, so the worlds start alike.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SETTLED_SECONDS = 1.0  # drift is measured from here: the drop from the reset height has settled by then


def stance_config(items: list[str], worlds: int, device: str, randomize: bool):
    from warp_quad.env.config import EnvConfig
    from warp_quad.utils.config import apply_overrides

    cfg = apply_overrides(EnvConfig(), list(items), source="--env") if items else EnvConfig()
    fixed = {"num_envs": worlds, "device": device, "action": {"mode": "offsets"}}
    fixed["randomization"] = {"enabled": bool(randomize)}
    return apply_overrides(cfg, fixed, source="stance")


def measure(cfg, seconds: float) -> list[dict]:
    """Rows at 1 s, 5 s, 10 s (those before `seconds`) and `seconds`: trunk height and joint drift since 1 s."""
    import numpy as np
    import torch

    from warp_quad.env.quadruped import QuadrupedEnv

    env = QuadrupedEnv(cfg)
    env.reset()
    offsets = torch.zeros(env.num_envs, env.num_agents, 3, device=env.device)
    times = sorted({t for t in (SETTLED_SECONDS, 5.0, 10.0) if t < seconds} | {seconds})
    steps = {int(round(t / env.control_dt)): t for t in times}
    rows, settled = [], None
    with torch.inference_mode():
        for step in range(max(steps) + 1):
            if step in steps:
                q = env.state_0.joint_q.numpy().reshape(env.num_envs, -1)
                height, joints = q[:, 2], q[:, 7:]  # free joint (position, quaternion), then the 12 leg joints
                settled = joints.copy() if settled is None else settled
                drift = np.abs(joints - settled)
                rows.append(
                    {
                        "seconds": steps[step],
                        "trunk_height_m": {"mean": float(height.mean()), "min": float(height.min())},
                        "joint_drift_rad": {"mean": float(drift.mean()), "max": float(drift.max())},
                    }
                )
            env.step(offsets)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python tools/stance_drift.py", description=__doc__.split("\n\n")[1])
    parser.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="env config item, repeatable")
    parser.add_argument("--seconds", type=float, default=19.9, help="how long to stand (within one episode)")
    parser.add_argument("--worlds", type=int, default=4)
    parser.add_argument("--randomize", action="store_true", help="domain randomisation on (each world differs)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", help="JSON file to write (must not exist)")
    args = parser.parse_args(argv)

    from warp_quad.utils.config import ConfigError

    if args.worlds < 1:
        parser.error(f"--worlds must be >= 1, got {args.worlds}")
    if args.out and Path(args.out).exists():
        parser.error(f"{args.out} exists: choose a new file")
    try:
        cfg = stance_config(args.env, args.worlds, args.device, args.randomize)
    except ConfigError as error:
        parser.error(str(error))
    episode = cfg.task.episode_seconds
    if not SETTLED_SECONDS < args.seconds < episode:
        parser.error(f"--seconds must be above {SETTLED_SECONDS:g} and below the episode's {episode:g} s")

    rows = measure(cfg, args.seconds)
    print("| time [s] | trunk height [m] (min) | joint drift since 1 s [rad] (max) |\n|---|---|---|")
    for row in rows:
        h, d = row["trunk_height_m"], row["joint_drift_rad"]
        print(f"| {row['seconds']:g} | {h['mean']:.4f} ({h['min']:.4f}) | {d['mean']:.4f} ({d['max']:.4f}) |")
    if args.out:
        from warp_quad.utils.atomic_io import write_json_atomic

        record = {"env": args.env, "worlds": args.worlds, "randomize": args.randomize, "device": args.device}
        write_json_atomic(Path(args.out), {**record, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
