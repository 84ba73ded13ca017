"""What `python -m warp_quad.train` runs once its arguments are parsed: the config (device defaults < --config
file < flags < key=value overrides, or a checkpoint's own config for --resume), the run directory's checks and
lock, the env and Runner on every rank, Runner.learn under Ctrl-C / SIGTERM handling, and the exit status."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import signal
import sys
import time

import torch

from warp_quad.learn.checkpoint import load_checkpoint
from warp_quad.learn.config import (
    MISSING,
    TASK_LEARNER_DEFAULTS,
    TrainConfig,
    complete_stored_config,
    for_device,
    lookup,
    parse_overrides,
    sectioned,
    update_from_dict,
)
from warp_quad.learn.distributed import RankGroup
from warp_quad.learn.env_factory import make_env
from warp_quad.learn.presets import config_path
from warp_quad.learn.run_dir import (
    RunDirError,
    check_not_in_use,
    check_resume_point,
    check_run_dir,
    checkpoint_run_dir,
    hold_run_dir,
)
from warp_quad.utils.cli_args import default_device
from warp_quad.utils.config import ConfigError, load_yaml, nest, number_from_text
from warp_quad.utils.devices import check_device

# flag -> (argparse attribute, where the setting lives in the config)
FLAGS = {
    "--task": ("task", ("env", "task", "name")),
    "--method": ("method", ("run", "method")),
    "--device": ("device", ("env", "device")),
    "--num-envs": ("num_envs", ("env", "num_envs")),
    "--max-samples": ("max_samples", ("run", "max_samples")),
    "--seed": ("seed", ("env", "seed")),
    "--run-dir": ("run_dir", ("run", "run_dir")),
}
CHANGEABLE_ON_RESUME = ("run.max_samples", "run.run_dir", "run.progress")


def flag_values(args: argparse.Namespace, overrides: dict) -> dict:
    """The flags given, as a config mapping; a flag and a key=value override of the same setting must agree."""
    given = []
    for flag, (attribute, keys) in FLAGS.items():
        value = getattr(args, attribute)
        if value is None:
            continue
        override = number_from_text(lookup(overrides, keys), type(value))  # run.max_samples=2e6 is a number
        if override is not MISSING and override != value:
            raise ConfigError(
                f"{flag} {value} and the override {'.'.join(keys)}={override!r} disagree; give the setting once"
            )
        given.append((list(keys), value))
    return nest(given)


def resolve_config(args: argparse.Namespace) -> TrainConfig:
    """Defaults for the device < --config file < flags < key=value overrides (a flag and an override of the same
    setting must agree), then the task's own learner settings where none of those set them; validated."""
    file_values = sectioned(load_yaml(config_path(args.config))) if args.config else {}
    override_values = parse_overrides(args.overrides)
    flags = flag_values(args, override_values)
    named = [lookup(values, ("env", "device")) for values in (flags, override_values, file_values)]
    cfg = for_device(next((device for device in named if device not in (MISSING, None)), default_device()))
    cfg = update_from_dict(cfg, file_values, source=f"config file {args.config!r}")
    cfg = update_from_dict(cfg, flags, source="command line")
    cfg = update_from_dict(cfg, override_values, source="overrides")
    cfg = with_task_learner_defaults(cfg, (file_values, flags, override_values))
    if args.no_progress:
        cfg = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, progress=False))
    return cfg


def with_task_learner_defaults(cfg: TrainConfig, given: tuple[dict, ...]) -> TrainConfig:
    """`cfg` with its task's own learner settings (TASK_LEARNER_DEFAULTS) where none of `given` (the config file,
    the flags, the overrides) sets them."""
    own = {
        key: value
        for key, value in TASK_LEARNER_DEFAULTS.get(cfg.env.task.name, {}).items()
        if all(lookup(sectioned(values), ("learner", key)) is MISSING for values in given)
    }
    return update_from_dict(cfg, {"learner": own}, source=f"{cfg.env.task.name}'s learner settings") if own else cfg


def _flat(values: dict, prefix: str = "") -> dict[str, object]:
    out = {}
    for key, value in values.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def config_differences(
    ours: TrainConfig, theirs: TrainConfig, ignore: tuple[str, ...] = ()
) -> list[tuple[str, object, object]]:
    """(key, our value, their value) of every setting (dotted key) that differs, but the keys in `ignore`."""
    mine, other = _flat(ours.to_dict()), _flat(theirs.to_dict())
    return [(key, mine[key], other.get(key)) for key in mine if key not in ignore and mine[key] != other.get(key)]


def resume_differences(saved: TrainConfig, requested: TrainConfig) -> list[tuple[str, object, object]]:
    """(key, requested value, checkpoint value) of every setting that would change the checkpoint's run."""
    return config_differences(requested, saved, CHANGEABLE_ON_RESUME)


def resume_config(args: argparse.Namespace) -> tuple[TrainConfig, str, int, int]:
    """The checkpoint's config, with run.max_samples / run_dir / progress changeable; (config, checkpoint, samples,
    iteration).

    Flags, a --config file and key=value overrides are accepted when they repeat the checkpoint's values (the
    original command line with --resume added); values that differ are refused, each named with its checkpoint value.
    """
    payload = load_checkpoint(args.resume)
    source = f"checkpoint {args.resume!r}"
    saved = update_from_dict(TrainConfig(), complete_stored_config(payload["config"]), source=source)
    file_values = sectioned(load_yaml(args.config)) if args.config else {}
    override_values = parse_overrides(args.overrides)
    flags = flag_values(args, override_values)
    requested = update_from_dict(saved, file_values, source=f"config file {args.config!r}")
    requested = update_from_dict(requested, flags, source="command line")
    requested = update_from_dict(requested, override_values, source="overrides")
    differences = resume_differences(saved, requested)
    if differences:
        flag_of = {".".join(keys): flag for flag, (_, keys) in FLAGS.items() if lookup(flags, keys) is not MISSING}
        named = [f"{flag_of[key]} {value}" if key in flag_of else f"{key}={value!r}" for key, value, _ in differences]
        listed = "; ".join(
            f"{name} (checkpoint: {saved_value!r})" for name, (_, _, saved_value) in zip(named, differences)
        )
        raise ConfigError(
            f"--resume continues the checkpoint's run with its own config, but the command line changes it: {listed}; "
            "drop these (only --max-samples, --run-dir and --no-progress may change) or start a new run"
        )
    run_dir_given = any(lookup(values, ("run", "run_dir")) not in (MISSING, "") for values in (flags, override_values))
    run_dir_given = run_dir_given or bool(lookup(file_values, ("run", "run_dir")) not in (MISSING, "", None))
    own_run = checkpoint_run_dir(args.resume)
    if run_dir_given and requested.run.run_dir:
        run_dir = requested.run.run_dir
    elif own_run is not None:
        run_dir = str(own_run)
    else:
        raise ConfigError(
            f"checkpoint {args.resume!r} is not inside a run's checkpoints/ directory, so the continued run has no "
            "directory of its own; pass --run-dir NEW_DIR"
        )
    run = dataclasses.replace(requested.run, run_dir=run_dir, progress=requested.run.progress and not args.no_progress)
    return dataclasses.replace(requested, run=run), args.resume, int(payload["samples"]), int(payload["iteration"])


@contextlib.contextmanager
def stop_on_signals(runner, prog: str):
    """First Ctrl-C / SIGTERM: finish the iteration, write a checkpoint, close the logs. A second one aborts."""

    def abort(signum, frame):
        raise KeyboardInterrupt

    def stop(signum, frame):
        name = signal.Signals(signum).name
        runner.request_stop(name)
        print(
            f"\n{prog}: {name}: stopping after this iteration and writing a checkpoint (again to abort)",
            file=sys.stderr,
        )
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


def take_run_dir(
    stack: contextlib.ExitStack, run_dir: str, checkpoint: str | None, iteration: int | None, ranks: RankGroup | None
) -> None:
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


def learn(runner, cfg: TrainConfig, ranks: RankGroup | None, prog: str) -> int:
    """Runner.learn with the signal handling, the closing message and the exit status of the command."""
    latest = runner.run_dir / "checkpoints" / "latest.pt"

    def say(message: str) -> None:  # rank 0 speaks for the run
        if runner.is_writer:
            print(message, file=sys.stderr)

    finished = False
    try:
        with stop_on_signals(runner, prog):
            last = runner.learn()
        finished = True
    except KeyboardInterrupt:
        say(
            f"{prog}: aborted during iteration {runner.iteration + 1}; the last checkpoint is the one written "
            f"before ({latest}, if any); logs are closed"
        )
        return EXIT_STOPPED["SIGINT"]
    except FloatingPointError as e:
        say(f"{prog}: error: {e}; the last good checkpoint is {latest}")
        return 1
    finally:
        if ranks is not None:
            ranks.close(wait_for_all=finished)  # a rank that failed must not wait for the others
    if runner.stop_reason is not None:
        say(
            f"{prog}: stopped by {runner.stop_reason} at iteration {runner.iteration} ({runner.samples} samples); "
            f"checkpoint {latest}; continue with: {prog} --resume {latest}"
        )
        return EXIT_STOPPED.get(runner.stop_reason, 1)
    if last and runner.is_writer:
        print(
            f"{cfg.env.task.name}/{cfg.run.method}: {runner.samples} samples{ranks_note(ranks)} in "
            f"{runner.wall_time:.0f} s "
            f"({last['samples_per_s']:.0f} samples/s last iteration), mean episode length "
            f"{last['mean_episode_length']:.1f}, {runner.checkpoint_count} checkpoint"
            f"{'' if runner.checkpoint_count == 1 else 's'} written in {runner.checkpoint_seconds:.1f} s; "
            f"results in {runner.run_dir}"
        )
    return 0


def run_config(args: argparse.Namespace, prog: str) -> tuple[TrainConfig | None, str | None, int | None]:
    """(config, checkpoint to resume or None, its iteration); config None when a resumed run has nothing to do
    (said on stderr)."""
    if not args.resume:
        return resolve_config(args), None, None
    cfg, checkpoint, samples_done, iteration = resume_config(args)
    if samples_done >= cfg.run.max_samples:
        print(
            f"{prog}: nothing to do: checkpoint {checkpoint} already has {samples_done} samples and the run "
            f"stops at {cfg.run.max_samples}; pass a larger --max-samples to train further",
            file=sys.stderr,
        )
        return None, checkpoint, iteration
    return cfg, checkpoint, iteration


def check_start(cfg: TrainConfig, checkpoint: str | None, iteration: int | None) -> None:
    """The device, and the run directory (on every rank, before any of them writes)."""
    check_device(cfg.env.device)
    run_dir = cfg.resolved_run_dir()
    check_not_in_use(run_dir)  # a run in progress is named as such, not as a finished one
    check_run_dir(run_dir, checkpoint)
    if checkpoint is not None:
        check_resume_point(run_dir, checkpoint, iteration)


def train(cfg: TrainConfig, checkpoint: str | None, iteration: int | None, prog: str) -> int:
    """Build the env and Runner (on this rank), resume, learn; the command's exit status."""
    from warp_quad.learn.runner import Runner

    run_dir = cfg.resolved_run_dir()
    ranks = RankGroup.from_environment(cfg.env.device)  # None unless torchrun started several processes
    with contextlib.ExitStack() as held:
        try:
            take_run_dir(held, run_dir, checkpoint, iteration, ranks)
            started = time.perf_counter()
            if ranks is None:
                env = make_env(cfg)
            else:  # the config keeps the device as given (so the same command line resumes); the env is on this rank's
                cfg = dataclasses.replace(
                    cfg, run=dataclasses.replace(cfg.run, progress=cfg.run.progress and ranks.is_writer)
                )
                env = make_env(cfg, world_offset=ranks.rank * cfg.env.num_envs, device=str(ranks.device))
            built = time.perf_counter()
            runner = Runner(env, cfg, ranks=ranks)
            if runner.is_writer:  # where a run's time goes before its first iteration (wall_time counts iterations)
                print(
                    f"{cfg.env.task.name}/{cfg.run.method}: {cfg.env.num_envs} worlds built in "
                    f"{built - started:.1f} s, the learner in {time.perf_counter() - built:.1f} s",
                    file=sys.stderr,
                )
            if checkpoint:
                runner.load(checkpoint)
                if runner.is_writer:
                    print(
                        f"resuming {checkpoint} at iteration {runner.iteration}, {runner.samples} samples",
                        file=sys.stderr,
                    )
        except BaseException:
            if ranks is not None:
                ranks.close(wait_for_all=False)  # the other ranks may not have failed the same way
            raise
        return learn(runner, cfg, ranks, prog)
