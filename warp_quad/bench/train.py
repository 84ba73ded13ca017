"""end-to-end training samples/s of ours, mappo and ppo, with the rollout / update split

Each method trains for a few iterations with its device defaults (`warp_quad.learn.config.for_device`) and any
`key=value` overrides of the learner or env (`learner.precision=bf16 learner.num_mini_batches=2`, as for train),
which the record keeps; the first iteration (kernel compilation, graph capture) is left out of the timing. The
environment's own stepping rate, measured in the same run, is the reference for "training reaches X % of the
stepping rate".
"""

from __future__ import annotations

import argparse
import tempfile

import torch
import warp as wp

from warp_quad.bench.rollout_phases import PHASES, RolloutPhases
from warp_quad.utils.cli_args import add_device_argument, add_output_argument

METHODS = ("ours", "mappo", "ppo")


# what the flags set: an override of these would be overwritten, so it is refused
FLAG_KEYS = {"env": ("num_envs", "device"), "run": ("method", "max_samples", "run_dir", "progress")}


def bench_config(
    method: str, device: str, num_envs: int, iterations: int, task: str, run_dir: str, overrides: dict | None = None
):
    """The validated run config of a benchmark: the device's training defaults, `overrides` (a nested mapping of
    config keys), then the benchmark's own sizes; no checkpoints. ConfigError names a bad override."""
    from warp_quad.learn.config import for_device, update_from_dict

    cfg = for_device(device)
    if overrides:
        cfg = update_from_dict(cfg, overrides, source="overrides")
    cfg = update_from_dict(
        cfg,
        {
            "env": {"task": {"name": task}, "num_envs": num_envs},
            "run": {
                "method": method,
                "run_dir": run_dir,
                "max_samples": iterations * cfg.learner.num_steps_per_env * num_envs,
                "progress": False,
            },
        },
    )
    cfg.learner.save_interval = 10**9
    cfg.validate()
    return cfg


def bench_runner(
    method: str, device: str, num_envs: int, iterations: int, task: str, run_dir: str, overrides: dict | None = None
):
    """A Runner of bench_config for `iterations` iterations (the training benchmark's and the profile's)."""
    from warp_quad.learn.env_factory import make_env
    from warp_quad.learn.runner import Runner

    cfg = bench_config(method, device, num_envs, iterations, task, run_dir, overrides)
    return Runner(make_env(cfg), cfg)


def time_training(
    method: str, device: str, num_envs: int, iterations: int, task: str = "walk4", overrides: dict | None = None
) -> dict:
    if device.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats(device)  # this measurement's peak, not the process's
    with tempfile.TemporaryDirectory(prefix="wq_bench_train_") as run_dir:
        runner = bench_runner(method, device, num_envs, iterations + 1, task, run_dir, overrides)
        steps = runner.cfg.learner.num_steps_per_env
        phases = RolloutPhases(runner)
        runner.iterate()  # compilation and graph capture, left out
        phases.reset()
        timed = [runner.iterate() for _ in range(iterations)]
        phase_seconds = phases.seconds()
    rollout = sum(r["rollout_time"] for r in timed)
    update = sum(r["update_time"] for r in timed)
    samples = len(timed) * steps * num_envs
    control_steps = len(timed) * steps
    phase_seconds["other"] = max(rollout - sum(phase_seconds.values()), 0.0)
    return {
        "method": method,
        "num_envs": num_envs,
        "iterations": len(timed),
        "samples": samples,
        "samples_per_s": samples / (rollout + update),
        "rollout_samples_per_s": samples / rollout,
        "rollout_fraction": rollout / (rollout + update),
        "rollout_s": rollout,
        "update_s": update,
        "peak_cuda_bytes": int(torch.cuda.max_memory_allocated(device)) if device.startswith("cuda") else None,
        # the rollout per control step, phase by phase (warp_quad/bench/rollout_phases.py)
        "rollout_ms_per_control_step": {k: 1000.0 * v / control_steps for k, v in phase_seconds.items()},
        "update_ms_per_control_step": 1000.0 * update / control_steps,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_device_argument(parser, "cpu or cuda:N", default="cpu")
    parser.add_argument("--num-envs", default="64", help="comma-separated world counts")
    parser.add_argument("--iterations", type=int, default=3, help="timed iterations per method (after one warm-up)")
    parser.add_argument("--methods", default=",".join(METHODS), help="comma-separated: ours, mappo, ppo")
    add_output_argument(parser, "JSON output path (default runs/bench/train_<device>.json)")
    parser.add_argument(
        "overrides", nargs="*", metavar="key=value", help="config overrides for every run, e.g. learner.precision=bf16"
    )


def check_overrides(items: list[str]) -> dict:
    """The nested mapping of `key=value` items, refusing what the flags set; ConfigError for a malformed item."""
    from warp_quad.learn.config import parse_overrides
    from warp_quad.utils.config import ConfigError

    overrides = parse_overrides(items)
    for section, keys in FLAG_KEYS.items():
        for key in keys:
            if key in overrides.get(section, {}):
                raise ConfigError(f"{section}.{key} is set by the command's flags, not by an override")
    return overrides


def main(args: argparse.Namespace) -> int:
    from warp_quad.bench.env import time_env
    from warp_quad.bench.records import record_header, record_path
    from warp_quad.utils.atomic_io import write_json_atomic
    from warp_quad.utils.config import ConfigError
    from warp_quad.utils.devices import check_device
    from warp_quad.utils.provenance import device_name

    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise SystemExit(f"bench train: unknown method(s) {bad}; allowed: {', '.join(METHODS)}")
    try:
        sizes = [int(s) for s in args.num_envs.split(",") if s.strip()]
    except ValueError:
        raise SystemExit(f"bench train: --num-envs must be comma-separated integers, got {args.num_envs!r}") from None
    if not sizes or min(sizes) < 1 or args.iterations < 1:
        raise SystemExit("bench train: world counts and --iterations must be positive")
    try:
        device = check_device(args.device)
        overrides = check_overrides(args.overrides)
        for n in sizes:  # unknown keys and bad values fail here, before any world is built, at every size
            for method in methods:
                bench_config(method, device, n, args.iterations + 1, "walk4", "unused", overrides)
    except ConfigError as err:
        raise SystemExit(f"bench train: {err}") from None
    wp.config.log_level = wp.LOG_WARNING
    print(f"train benchmark on {device} ({device_name(device)})" + "".join(f" {o}" for o in args.overrides))
    print("| worlds | method | training samples/s | rollout share | env stepping env-steps/s | training / stepping |")
    print("|---|---|---|---|---|---|")
    rows = []
    for n in sizes:
        stepping = time_env(n, device, steps=50, mode="ours")["env_steps_per_s"]
        for method in methods:
            row = time_training(method, device, n, args.iterations, overrides=overrides)
            row["env_steps_per_s"] = stepping
            row["training_over_stepping"] = row["samples_per_s"] / stepping
            rows.append(row)
            print(
                f"| {n} | {method} | {row['samples_per_s']:,.0f} | {row['rollout_fraction']:.0%} | {stepping:,.0f} | "
                f"{row['training_over_stepping']:.0%} |",
                flush=True,
            )
    print("\none control step of the rollout, device timeline [ms] (then the update's share of it)")
    print(f"| worlds | method | {' | '.join(PHASES)} | other | update |")
    print("|---|---|" + "---|" * (len(PHASES) + 2))
    for row in rows:
        ms = row["rollout_ms_per_control_step"]
        cells = " | ".join(f"{ms[k]:.2f}" for k in (*PHASES, "other"))
        print(f"| {row['num_envs']} | {row['method']} | {cells} | {row['update_ms_per_control_step']:.2f} |")
    info = {
        **record_header(device),
        "overrides": list(args.overrides),
    }
    out = record_path(args.out, "train", device)
    write_json_atomic(out, {**info, "results": rows})
    print(f"wrote {out}")
    return 0
