"""What the evaluate command runs once its arguments are parsed: its flags (`add_evaluate_arguments`), the checks of
the input, the output and the sizes before any work, the evaluation and its JSON (`evaluate_command`)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from warp_quad.env.config import FAILURE_MODES, TASKS
from warp_quad.eval.engine import CPU_BATCH, command_policy, default_batch_size, default_output, evaluate
from warp_quad.eval.failures import failure_changes
from warp_quad.eval.rollout import ACTION_SAMPLING, SCRIPTED_POLICIES, Policy
from warp_quad.kernels.conventions import LEGS
from warp_quad.learn.output_paths import check_input, check_output
from warp_quad.sizes import check_evaluate_size
from warp_quad.utils.atomic_io import write_json_atomic
from warp_quad.utils.cli_args import (
    add_device_argument,
    add_output_argument,
    add_overwrite_flag,
    add_seed_argument,
    default_device,
    nonnegative_seconds,
    positive_float,
    positive_int,
)
from warp_quad.utils.config import apply_overrides
from warp_quad.utils.devices import check_device
from warp_quad.utils.file_kinds import EVALUATION_JSON, POLICY_INPUTS


def add_evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    """The evaluate command's flags."""
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--checkpoint",
        metavar="CKPT",
        help="learner checkpoint (.pt), or a TorchScript policy from export_policy, to evaluate",
    )
    source.add_argument(
        "--policy",
        choices=(*SCRIPTED_POLICIES, "mpc"),
        help="scripted policy, or the sampling MPC baseline, instead of a checkpoint",
    )
    parser.add_argument("--task", choices=TASKS, help="task of a scripted --policy (a checkpoint brings its own)")
    parser.add_argument("--episodes", type=positive_int, default=300, help="episodes, one per world (default 300)")
    add_device_argument(parser)
    add_seed_argument(parser, "evaluation seed (default 0)")
    parser.add_argument("--no-randomization", action="store_true", help="switch domain randomisation off")
    parser.add_argument(
        "--batch-size",
        type=positive_int,
        help=f"worlds per batch (default: all episodes on CUDA, {CPU_BATCH} on the CPU)",
    )
    parser.add_argument(
        "--episode-seconds",
        type=positive_float,
        help="override the task's time limit (smoke tests only; Table 1 uses the task's)",
    )
    parser.add_argument(
        "--mpc",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="planner setting of --policy mpc, repeatable (samples, horizon, knots, noise, "
        "replan_every, ...; docs/MPC.md)",
    )
    add_failure_arguments(parser, "evaluate")
    parser.add_argument(
        "--sample-actions",
        choices=ACTION_SAMPLING,
        help="with --checkpoint: draw the RMP choice, the continuous action or both from the policy's distribution "
        "as training does (seeded by --seed) instead of taking its mode, to measure how much of training's success "
        "the noise carries; not Table 1's protocol (the report lists such evaluations apart)",
    )
    add_output_argument(
        parser, "evaluation JSON (default <run>/eval/<ckpt>_seed<K>[_<failure>][_sampled-<what>].json)", metavar="FILE"
    )
    add_overwrite_flag(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_failure_arguments(parser: argparse.ArgumentParser, verb: str) -> None:
    """--failure, --failure-legs and --failure-at: any policy under a leg failure mid-episode (evaluate, play)."""
    parser.add_argument(
        "--failure",
        choices=FAILURE_MODES[1:],
        help=f"{verb} under a leg failure mid-episode at the task's failure window (docs/FAILURES.md): the failed "
        "leg is penalised from then on (lift) or unpowered (limp)",
    )
    parser.add_argument(
        "--failure-legs",
        type=leg_list,
        metavar="LEGS",
        help="with --failure: the legs that may fail, comma-separated (default: any leg the task does not "
        "penalise); a leg the policy's task penalises is the one that fails instead",
    )
    parser.add_argument(
        "--failure-at",
        type=nonnegative_seconds,
        metavar="SECONDS",
        help="with --failure or a failure task's policy: the leg fails at this time into every episode instead of "
        "at a time drawn from the task's failure window",
    )


def leg_list(text: str) -> tuple[str, ...]:
    """'LF,RH' -> ('LF', 'RH'), for --failure-legs."""
    legs = tuple(part.strip().upper() for part in text.split(",") if part.strip())
    bad = [leg for leg in legs if leg not in LEGS]
    if not legs or bad:
        raise argparse.ArgumentTypeError(f"expected legs out of {', '.join(LEGS)}, comma-separated, got {text!r}")
    return legs


def under_failure(policy: Policy, mode: str | None, legs: tuple[str, ...] | None, at: float | None = None) -> Policy:
    """`policy` with its environment failing a leg mid-episode (`eval.failures.failure_changes`; mode None keeps a
    failure task's own), at `at` seconds into every episode when given."""
    changes = {} if mode is None else failure_changes(policy.env_config.task, mode, legs)
    if at is not None:
        changes["failure_window"] = [at, at]
    return dataclasses.replace(
        policy, env_config=apply_overrides(policy.env_config, {"task": changes}, source="--failure")
    )


def failure_from_args(policy: Policy, args: argparse.Namespace) -> Policy:
    """`policy` under the failure the flags of add_failure_arguments ask for (itself when none); ValueError names a
    flag that needs another."""
    if args.failure_legs is not None and args.failure is None:
        raise ValueError("--failure-legs needs --failure lift or --failure limp")
    if args.failure_at is not None and args.failure is None and policy.env_config.task.failure_mode == "none":
        raise ValueError(
            f"--failure-at needs --failure lift or --failure limp (a {policy.task} policy has no failure of its own)"
        )
    if args.failure is None and args.failure_at is None:
        return policy
    return under_failure(policy, args.failure, args.failure_legs, args.failure_at)


def failure_suffix(args: argparse.Namespace) -> str:
    """'_limp-RH_at5s' for a default output name: the failure flags given."""
    suffix = "" if args.failure is None else f"_{args.failure}"
    if args.failure_legs is not None:
        suffix += "-" + "".join(args.failure_legs)
    if args.failure_at is not None:
        suffix += f"_at{args.failure_at:g}s"
    return suffix


def evaluate_command(args: argparse.Namespace) -> tuple[dict, Path]:
    """The evaluate command on its parsed flags (`add_evaluate_arguments`): every check before any work, the
    evaluation, its JSON written atomically; (the record, the file written)."""
    check_input(
        args.checkpoint, "--checkpoint", POLICY_INPUTS, "a training checkpoint or an exported TorchScript policy"
    )
    device = check_device(args.device or default_device())
    policy = command_policy(args.checkpoint, args.policy, args.task, device, args.seed, args.mpc, args.sample_actions)
    default = default_output(policy, args.seed)
    policy = failure_from_args(policy, args)
    default = default.with_name(f"{default.stem}{failure_suffix(args)}{default.suffix}")
    if args.sample_actions is not None:
        default = default.with_name(f"{default.stem}_sampled-{args.sample_actions}{default.suffix}")
    out = check_output(
        args.out or default,
        "--out",
        writes=EVALUATION_JSON,
        suffixes=(".json",),
        overwrite=args.overwrite,
        inputs=[args.checkpoint],
    )
    check_evaluate_size(
        policy.env_config,
        episodes=args.episodes,
        device=device,
        batch_size=args.batch_size or default_batch_size(policy, args.episodes, device),
        episode_seconds=args.episode_seconds,
    )
    record = evaluate(
        policy,
        episodes=args.episodes,
        device=device,
        seed=args.seed,
        randomize=not args.no_randomization,
        batch_size=args.batch_size,
        episode_seconds=args.episode_seconds,
        progress=not args.no_progress,
    )
    write_json_atomic(out, record)
    return record, out
