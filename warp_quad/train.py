"""Train the leg agents: python -m warp_quad.train [--task ...] [--method ...] [key=value ...]

    python -m warp_quad.train --device cpu                       # the default CPU run (~10 min on 2 cores)
    python -m warp_quad.train --task walk2 --method ppo --device cuda:0 --seed 3
    python -m warp_quad.train --config runs/walk4_ours_seed0/config.yaml      # repeat a run
    python -m warp_quad.train --config configs/walk2_ours.yaml                # a paper preset (or just walk2_ours)
    python -m warp_quad.train --resume runs/walk4_ours_seed0/checkpoints/latest.pt --max-samples 2e6
    python -m warp_quad.train learner.entropy_coef_discrete=0.005 env.randomization.enabled=false
    torchrun --standalone --nproc_per_node=4 -m warp_quad.train --device cuda     # 4 GPUs, 4096 worlds each

Config precedence: device defaults (warp_quad.learn.config.for_device) < --config FILE < flags <
key=value overrides (a TrainConfig field, learner.<field>, a bare learner field name, or
env.<section>.<field>, a change to the environment's EnvConfig). --resume takes the whole config from the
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
import contextlib
import dataclasses
import signal
import sys

import torch

from warp_quad.cli import check_input, command
from warp_quad.env.config import TASKS
from warp_quad.learn.checkpoint import CheckpointError, load_checkpoint
from warp_quad.learn.config import (
    METHODS, TrainConfig, complete_stored_config, env_config, for_device, parse_overrides, update_from_dict,
)
from warp_quad.learn.distributed import RankGroup
from warp_quad.learn.presets import config_path
from warp_quad.learn.env_factory import make_env
from warp_quad.learn.run_dir import (
    RunDirError, check_not_in_use, check_resume_point, check_run_dir, checkpoint_run_dir, hold_run_dir,
)
from warp_quad.sizes import check_train_size
from warp_quad.utils.cli_args import default_device, nonnegative_int, positive_count
from warp_quad.utils.config import ConfigError, load_yaml, to_dict
from warp_quad.utils.devices import DEVICE_FORMAT, canonical_device, check_device
from warp_quad.utils.file_kinds import TRAINING_CHECKPOINT

PROG = "python -m warp_quad.train"


def device_arg(text: str) -> str:
    try:
        canonical_device(text)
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
    file_values = load_yaml(config_path(args.config)) if args.config else {}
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


# flag -> TrainConfig field, for naming a value by how the user gave it
FLAG_FIELDS = {"--task": "task", "--method": "method", "--device": "device", "--num-envs": "num_envs",
               "--max-samples": "max_samples", "--seed": "seed", "--run-dir": "run_dir"}
CHANGEABLE_ON_RESUME = ("max_samples", "run_dir", "progress")


def _flat(values: dict, prefix: str = "") -> dict[str, object]:
    out = {}
    for key, value in values.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _resolved_env_settings(cfg: TrainConfig) -> dict[str, object]:
    return _flat(to_dict(env_config(dataclasses.replace(cfg, device="cpu"))), "env.")  # settings, not the machine


def resume_differences(saved: TrainConfig, requested: TrainConfig) -> list[tuple[str, object, object]]:
    """(key, requested value, checkpoint value) of every setting that would change the checkpoint's run."""
    skip = set(CHANGEABLE_ON_RESUME) | {"env"}
    ours = {k: v for k, v in _flat(requested.to_dict()).items() if k.split(".")[0] not in skip}
    theirs = {k: v for k, v in _flat(saved.to_dict()).items() if k.split(".")[0] not in skip}
    differences = [(key, ours[key], theirs[key]) for key in ours if ours[key] != theirs[key]]
    if requested.env != saved.env:  # the same env unless the resolved settings differ
        ours, theirs = _resolved_env_settings(requested), _resolved_env_settings(saved)
        differences += [(key, ours[key], theirs[key]) for key in ours if ours[key] != theirs[key]]
    return differences


def resume_config(args: argparse.Namespace) -> tuple[TrainConfig, str, int, int]:
    """The checkpoint's config, with max_samples / run_dir / progress changeable; (config, checkpoint, samples,
    iteration).

    Flags, a --config file and key=value overrides are accepted when they repeat the checkpoint's values (the
    original command line with --resume added); values that differ are refused, each named with its checkpoint value.
    """
    payload = load_checkpoint(args.resume)
    source = f"checkpoint {args.resume!r}"
    saved = update_from_dict(TrainConfig(), complete_stored_config(payload["config"]), source=source)
    file_values = load_yaml(args.config) if args.config else {}
    override_values = parse_overrides(args.overrides)
    flags = {field: getattr(args, field) for field in FLAG_FIELDS.values() if getattr(args, field) is not None}
    requested = update_from_dict(saved, file_values, source=f"config file {args.config!r}")
    requested = update_from_dict(requested, flags, source="command line")
    requested = update_from_dict(requested, override_values, source="overrides")
    differences = resume_differences(saved, requested)
    if differences:
        flag_of = {field: flag for flag, field in FLAG_FIELDS.items() if field in flags}
        named = [f"{flag_of[key]} {value}" if key in flag_of else f"{key}={value!r}" for key, value, _ in differences]
        listed = "; ".join(f"{name} (checkpoint: {saved_value!r})" for name, (_, _, saved_value) in zip(named, differences))
        raise ConfigError(
            f"--resume continues the checkpoint's run with its own config, but the command line changes it: {listed}; "
            "drop these (only --max-samples, --run-dir and --no-progress may change) or start a new run"
        )
    run_dir_given = "run_dir" in flags or "run_dir" in override_values or bool(file_values.get("run_dir"))
    own_run = checkpoint_run_dir(args.resume)
    if run_dir_given and requested.run_dir:
        run_dir = requested.run_dir
    elif own_run is not None:
        run_dir = str(own_run)
    else:
        raise ConfigError(
            f"checkpoint {args.resume!r} is not inside a run's checkpoints/ directory, so the continued run has no "
            "directory of its own; pass --run-dir NEW_DIR"
        )
    cfg = dataclasses.replace(requested, run_dir=run_dir, progress=requested.progress and not args.no_progress)
    return cfg, args.resume, int(payload["samples"]), int(payload["iteration"])


@contextlib.contextmanager
def stop_on_signals(runner):
    """First Ctrl-C / SIGTERM: finish the iteration, write a checkpoint, close the logs. A second one aborts."""

    def abort(signum, frame):
        raise KeyboardInterrupt

    def stop(signum, frame):
        name = signal.Signals(signum).name
        runner.request_stop(name)
        print(f"\n{PROG}: {name}: stopping after this iteration and writing a checkpoint (again to abort)",
              file=sys.stderr)
        for sig in STOP_SIGNALS:
            signal.signal(sig, abort)

    previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    for sig in STOP_SIGNALS:
        signal.signal(sig, stop)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
EXIT_STOPPED = {"SIGINT": 128 + signal.SIGINT, "SIGTERM": 128 + signal.SIGTERM}


def ranks_note(ranks: RankGroup | None) -> str:
    return "" if ranks is None else f" over {ranks.world_size} processes"


def take_run_dir(stack: contextlib.ExitStack, run_dir: str, checkpoint: str | None, iteration: int | None,
                 ranks: RankGroup | None) -> None:
    """Hold the run directory's lock for the rest of ``stack`` (rank 0), and check it again under the lock; every
    rank learns whether rank 0 got it."""
    error = None
    if ranks is None or ranks.is_writer:
        try:
            stack.enter_context(hold_run_dir(run_dir))
            check_run_dir(run_dir, checkpoint)  # again: another process may have written a run since the first check
            if checkpoint is not None:
                check_resume_point(run_dir, checkpoint, iteration)
        except RunDirError as failure:
            error = failure
    if ranks is not None:
        failed = ranks.sum_(torch.tensor([float(error is not None)], device=ranks.device))
        if error is None and float(failed[0]) > 0:
            raise RunDirError(f"rank 0 could not take the run directory {run_dir!r}; its message says why")
    if error is not None:
        raise error


@command(PROG, CheckpointError)
def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_intermixed_args(argv)  # key=value overrides may stand between flags
    from warp_quad.learn.runner import Runner

    check_input(args.resume, "--resume", (TRAINING_CHECKPOINT,), "a training checkpoint (<run>/checkpoints/*.pt)")
    check_input(args.config, "--config", (), "a YAML config (a run's config.yaml or a preset); --resume continues "
                                             "a checkpoint")
    checkpoint = iteration = None
    if args.resume:
        cfg, checkpoint, samples_done, iteration = resume_config(args)
        if samples_done >= cfg.max_samples:
            print(f"{PROG}: nothing to do: checkpoint {checkpoint} already has {samples_done} samples and the run "
                  f"stops at {cfg.max_samples}; pass a larger --max-samples to train further", file=sys.stderr)
            return 0
    else:
        cfg = resolve_config(args)
    check_device(cfg.device)
    run_dir = cfg.resolved_run_dir()
    check_not_in_use(run_dir)  # a run in progress is named as such, not as a finished one
    check_run_dir(run_dir, checkpoint)  # on every rank, before any of them writes
    if checkpoint is not None:
        check_resume_point(run_dir, checkpoint, iteration)
    check_train_size(cfg)  # before the env allocates its worlds
    ranks = RankGroup.from_environment(cfg.device)  # None unless torchrun started several processes
    with contextlib.ExitStack() as held:
        try:
            take_run_dir(held, run_dir, checkpoint, iteration, ranks)
            if ranks is None:
                env = make_env(cfg)
            else:  # the config keeps the device as given (so the same command line resumes); the env is on this rank's
                cfg = dataclasses.replace(cfg, progress=cfg.progress and ranks.is_writer)
                env = make_env(dataclasses.replace(cfg, device=str(ranks.device)), world_offset=ranks.rank * cfg.num_envs)
            runner = Runner(env, cfg, ranks=ranks)
            if checkpoint:
                runner.load(checkpoint)
                if runner.is_writer:
                    print(f"resuming {checkpoint} at iteration {runner.iteration}, {runner.samples} samples",
                          file=sys.stderr)
        except BaseException:
            if ranks is not None:
                ranks.close(wait_for_all=False)  # the other ranks may not have failed the same way
            raise
        return learn(runner, cfg, ranks)


def learn(runner, cfg: TrainConfig, ranks: RankGroup | None) -> int:
    """Runner.learn with the signal handling, the closing message and the exit status of the command."""
    latest = runner.run_dir / "checkpoints" / "latest.pt"

    def say(message: str) -> None:  # rank 0 speaks for the run
        if runner.is_writer:
            print(message, file=sys.stderr)

    finished = False
    try:
        with stop_on_signals(runner):
            last = runner.learn()
        finished = True
    except KeyboardInterrupt:
        say(f"{PROG}: aborted during iteration {runner.iteration + 1}; the last checkpoint is the one written "
            f"before ({latest}, if any); logs are closed")
        return EXIT_STOPPED["SIGINT"]
    except FloatingPointError as e:
        say(f"{PROG}: error: {e}; the last good checkpoint is {latest}")
        return 1
    finally:
        if ranks is not None:
            ranks.close(wait_for_all=finished)  # a rank that failed must not wait for the others
    if runner.stop_reason is not None:
        say(f"{PROG}: stopped by {runner.stop_reason} at iteration {runner.iteration} ({runner.samples} samples); "
            f"checkpoint {latest}; continue with: {PROG} --resume {latest}")
        return EXIT_STOPPED.get(runner.stop_reason, 1)
    if last and runner.is_writer:
        print(
            f"{cfg.task}/{cfg.method}: {runner.samples} samples{ranks_note(ranks)} in {runner.wall_time:.0f} s "
            f"({last['samples_per_s']:.0f} samples/s last iteration), mean episode length {last['mean_episode_length']:.1f}; "
            f"results in {runner.run_dir}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
