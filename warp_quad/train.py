"""Train the leg agents: python -m warp_quad.train [--task ...] [--method ...] [key=value ...]

    python -m warp_quad.train --device cpu                       # the default CPU run (~10 min on 2 cores)
    python -m warp_quad.train --task walk2 --method ppo --device cuda:0 --seed 3
    python -m warp_quad.train --config runs/walk4_ours_seed0/config.yaml      # repeat a run
    python -m warp_quad.train --config configs/walk2_ours.yaml                # a paper preset (or just walk2_ours)
    python -m warp_quad.train --resume runs/walk4_ours_seed0/checkpoints/latest.pt --max-samples 2e6
    python -m warp_quad.train learner.entropy_coef_discrete=0.005 env.randomization.enabled=false
    torchrun --standalone --nproc_per_node=4 -m warp_quad.train --device cuda     # 4 GPUs, 4096 worlds each

Config precedence: device defaults (warp_quad.learn.config.for_device) < --config FILE < flags <
key=value overrides, by section: env.<field> (the EnvConfig: env.num_envs, env.seed, env.task.name, env.sim.dt),
learner.<field>, run.<field> (method, max_samples, run_dir, ...); a bare learner field (gamma=0.98) and the flat
spellings of before the sections (num_envs=8, task=walk3) go to their section; a flag and an override of the same
setting must agree. --resume takes the whole config from the
checkpoint: the original command line plus --resume is accepted, values that differ from the checkpoint's are
refused; only --max-samples, --run-dir and --no-progress may change. A new run never goes into a directory that
holds a run, an older checkpoint of a run that went on continues only into a new --run-dir, and while a process
trains into a directory no other one can (an OS lock, .train.lock). Ctrl-C (or SIGTERM) stops after the current
iteration with a checkpoint; a second Ctrl-C aborts. Runs are never overwritten: train has no --overwrite.

Under torchrun every process (rank) trains --num-envs worlds of its own on cuda:LOCAL_RANK (or the CPU) and
--max-samples counts the samples of all ranks; docs/DISTRIBUTED.md.
"""

from __future__ import annotations

import argparse
import sys

from warp_quad.cli import add_device_argument, add_output_argument, add_seed_argument, check_input, command, device_arg
from warp_quad.env.config import TASKS
from warp_quad.learn.checkpoint import CheckpointError
from warp_quad.learn.config import METHODS
from warp_quad.learn.distributed import end_rank_process, launched_by_torchrun
from warp_quad.learn.launch import check_start, resolve_config, run_config, train  # noqa: F401  (resolve_config: tests)
from warp_quad.sizes import check_train_size
from warp_quad.utils.cli_args import positive_count
from warp_quad.utils.file_kinds import TRAINING_CHECKPOINT

PROG = "python -m warp_quad.train"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Train ANYmal C leg agents (ours / mappo / ppo) on a walking task.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    parser.add_argument("--task", choices=TASKS, help="task (default walk4)")
    parser.add_argument("--method", choices=METHODS, help="learning method (default ours)")
    add_device_argument(parser, type=device_arg)
    parser.add_argument("--num-envs", type=positive_count, help="number of worlds (default 4096 on CUDA, 128 on CPU)")
    parser.add_argument("--max-samples", type=positive_count, help="environment samples to train for")
    add_seed_argument(parser, "random seed (default 0)", default=None)
    add_output_argument(parser, "output directory (default runs/<task>_<method>_seed<seed>)", flag="--run-dir")
    parser.add_argument("--resume", metavar="CKPT", help="continue training from a checkpoint")
    parser.add_argument("--config", metavar="FILE", help="YAML config (e.g. a run's config.yaml)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides, e.g. learner.gamma=0.98")
    return parser


@command(PROG, CheckpointError)
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_intermixed_args(argv)  # key=value overrides may stand between flags
    check_input(args.resume, "--resume", (TRAINING_CHECKPOINT,), "a training checkpoint (<run>/checkpoints/*.pt)")
    check_input(
        args.config, "--config", (), "a YAML config (a run's config.yaml or a preset); --resume continues a checkpoint"
    )
    cfg, checkpoint, iteration = run_config(args, PROG)
    if cfg is None:
        return 0
    check_start(cfg, checkpoint, iteration)
    check_train_size(cfg)  # before the env allocates its worlds
    return train(cfg, checkpoint, iteration, PROG)


if __name__ == "__main__":
    status = main()
    if launched_by_torchrun():
        end_rank_process(status)
    sys.exit(status)
