"""Train the leg agents: python -m warp_quad.train [--task ...] [--method ...] [key=value ...]

    python -m warp_quad.train --device cpu                       # the default CPU run (~10 min on 2 cores)
    python -m warp_quad.train --task walk2 --method ppo --device cuda:0 --seed 3
    python -m warp_quad.train --config runs/walk4_ours_seed0/config.yaml      # repeat a run
    python -m warp_quad.train --resume runs/walk4_ours_seed0/checkpoints/latest.pt --max-samples 2e6
    python -m warp_quad.train learner.entropy_coef_discrete=0.005 env.randomization.enabled=false

Config precedence: device defaults (warp_quad.learn.config.for_device) < --config FILE < flags <
key=value overrides (a TrainConfig field, learner.<field>, a bare learner field name, or
env.<section>.<field>, a change to the environment's EnvConfig). --resume takes the whole config from the checkpoint; only
--max-samples, --run-dir and --no-progress may be given with it.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from warp_quad.env.config import TASKS
from warp_quad.learn.checkpoint import CheckpointError, load_checkpoint
from warp_quad.learn.config import METHODS, TrainConfig, check_device, for_device, parse_overrides, update_from_dict
from warp_quad.learn.env_factory import make_env
from warp_quad.utils.cli_args import default_device, nonnegative_int, positive_count
from warp_quad.utils.config import ConfigError, load_yaml
from warp_quad.utils.devices import DEVICE_FORMAT
from warp_quad.utils.devices import check_device as check_device_available

PROG = "python -m warp_quad.train"


def device_arg(text: str) -> str:
    try:
        check_device(text)
    except ConfigError:
        raise argparse.ArgumentTypeError(f"must be {DEVICE_FORMAT}, got {text!r}") from None
    return text


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Train ANYmal C leg agents (ours / mappo / ppo) on a walking task.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    parser.add_argument("--task", choices=TASKS, help="task (default walk4)")
    parser.add_argument("--method", choices=METHODS, help="learning method (default ours)")
    parser.add_argument("--device", type=device_arg, help="cpu or cuda:N (default: cuda:0 if available, else cpu)")
    parser.add_argument("--num-envs", type=positive_count, help="number of worlds (default 4096 on CUDA, 128 on CPU)")
    parser.add_argument("--max-samples", type=positive_count, help="environment samples to train for")
    parser.add_argument("--seed", type=nonnegative_int, help="random seed (default 0)")
    parser.add_argument("--run-dir", help="output directory (default runs/<task>_<method>_seed<seed>)")
    parser.add_argument("--resume", metavar="CKPT", help="continue training from a checkpoint")
    parser.add_argument("--config", metavar="FILE", help="YAML config (e.g. a run's config.yaml)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides, e.g. learner.gamma=0.98")
    return parser


def resolve_config(args: argparse.Namespace) -> TrainConfig:
    """Defaults for the device < --config file < flags < key=value overrides; validated."""
    file_values = load_yaml(args.config) if args.config else {}
    override_values = parse_overrides(args.overrides)
    device = args.device or override_values.get("device") or file_values.get("device") or default_device()
    cfg = for_device(device)
    cfg = update_from_dict(cfg, file_values, source=f"config file {args.config!r}")
    flags = {
        "task": args.task,
        "method": args.method,
        "device": args.device,
        "num_envs": args.num_envs,
        "max_samples": args.max_samples,
        "seed": args.seed,
        "run_dir": args.run_dir,
    }
    cfg = update_from_dict(cfg, {k: v for k, v in flags.items() if v is not None}, source="command line")
    cfg = update_from_dict(cfg, override_values, source="overrides")
    if args.no_progress:
        cfg = dataclasses.replace(cfg, progress=False)
    return cfg


def resume_config(args: argparse.Namespace) -> tuple[TrainConfig, str]:
    """The checkpoint's config, with only max_samples / run_dir / progress changeable."""
    conflicting = [
        flag
        for flag, value in (
            ("--task", args.task), ("--method", args.method), ("--device", args.device),
            ("--num-envs", args.num_envs), ("--seed", args.seed), ("--config", args.config),
        )
        if value is not None
    ]
    if args.overrides:
        conflicting.append("key=value overrides")
    if conflicting:
        raise ConfigError(
            f"--resume continues the checkpoint's run with its own config; drop {', '.join(conflicting)} "
            "(only --max-samples, --run-dir and --no-progress may change)"
        )
    payload = load_checkpoint(args.resume)
    cfg = update_from_dict(TrainConfig(), payload["config"], source=f"checkpoint {args.resume!r}")
    ckpt = Path(args.resume)
    run_dir = args.run_dir or (str(ckpt.parent.parent) if ckpt.parent.name == "checkpoints" else cfg.resolved_run_dir())
    cfg = dataclasses.replace(cfg, run_dir=run_dir)
    if args.max_samples is not None:
        cfg = dataclasses.replace(cfg, max_samples=args.max_samples)
    if args.no_progress:
        cfg = dataclasses.replace(cfg, progress=False)
    return cfg, args.resume


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from warp_quad.learn.runner import Runner

    try:
        if args.resume:
            cfg, checkpoint = resume_config(args)
        else:
            cfg, checkpoint = resolve_config(args), None
        check_device_available(cfg.device)
        env = make_env(cfg)
        runner = Runner(env, cfg)
        if checkpoint:
            runner.load(checkpoint)
            print(f"resuming {checkpoint} at iteration {runner.iteration}, {runner.samples} samples", file=sys.stderr)
    except (ConfigError, CheckpointError, FileNotFoundError) as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    last = runner.learn()
    if last:
        print(
            f"{cfg.task}/{cfg.method}: {runner.samples} samples in {runner.wall_time:.0f} s "
            f"({last['samples_per_s']:.0f} samples/s last iteration), mean episode length {last['mean_episode_length']:.1f}; "
            f"results in {runner.run_dir}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
