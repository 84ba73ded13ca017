"""Evaluate a policy the way the paper's Table 1 does.

    python -m warp_quad.evaluate --checkpoint CKPT [--episodes 300] [--device cuda:0] [--seed K]
                                 [--no-randomization] [--out FILE] [--batch-size B]
    python -m warp_quad.evaluate --policy zero --task walk4 ...        # a scripted baseline, no checkpoint
    python -m warp_quad.evaluate --policy mpc --task walk2 [--mpc samples=512 --mpc horizon=25 ...]

Runs the policy deterministically (the mode of each head) in batched worlds, one episode per world
(all episodes at once on a GPU, in batches of --batch-size worlds on the CPU), and reports the mean
absolute deviation of the centre of mass from its target in x, y, z, the success rate (episodes that
reach the time limit without falling) with its 95% Wilson interval, the mean episode length and how
often each RMP was chosen. Writes the evaluation JSON (schema in warp_quad.eval.record) atomically and
prints a markdown row. `--policy mpc` is the sampling MPC baseline (docs/MPC.md): it needs no checkpoint,
plans on copies of the evaluated worlds, and its JSON also holds the planner's settings and cost.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import torch

from warp_quad.cli import add_overwrite_flag, check_input, check_output, command
from warp_quad.sizes import check_evaluate_size
from warp_quad.utils.atomic_io import write_json_atomic
from warp_quad.utils.cli_args import default_device, nonnegative_int, positive_float, positive_int
from warp_quad.utils.file_kinds import EVALUATION_JSON, POLICY_INPUTS
from warp_quad.eval.record import DETAIL_HEADER, build_record, detail_row
from warp_quad.learn.checkpoint import CheckpointError
from warp_quad.env.config import TASKS
from warp_quad.utils.devices import check_device
from warp_quad.eval.metrics import summarize_episodes
from warp_quad.eval.progress import StepProgress
from warp_quad.eval.rollout import SCRIPTED_POLICIES, Policy, make_eval_env, policy_from_args
from warp_quad.mpc.config import apply_overrides as planner_overrides, for_device as planner_defaults
from warp_quad.mpc.controller import MPCController, mpc_train_config

PROG = "python -m warp_quad.evaluate"
EXTRA_STEPS = 4  # steps past the time limit allowed for the env to report its time-outs
CHECK_EVERY = 50  # steps between host-side checks whether every world's first episode has ended
CPU_BATCH = 32


def rollout_first_episodes(env, act, record_choice: bool, on_step=None) -> dict[str, np.ndarray]:
    """Run every world until its first episode ends; per-step records [T, N, ...] as numpy arrays.

    The RMP choice recorded is the one the env applied (`info["rmp_choice"]`, which differs from the policy's
    under an `action.choice` override) when the env reports it; leg contacts are recorded when it reports them.

    Records stay on the env's device during the rollout (preallocated, one device copy per step);
    the host syncs only every CHECK_EVERY steps and from the time limit on, to see whether every
    world's first episode has ended.
    """
    n, limit = env.num_envs, env.max_episode_length
    horizon = limit + EXTRA_STEPS
    device = env.device
    com_error = torch.zeros(horizon, n, 3, device=device)
    terminated = torch.zeros(horizon, n, dtype=torch.bool, device=device)
    truncated = torch.zeros(horizon, n, dtype=torch.bool, device=device)
    choice = torch.zeros(horizon, n, env.num_agents, dtype=torch.int8, device=device) if record_choice else None
    leg_contact = None
    ended = torch.zeros(n, dtype=torch.bool, device=device)
    obs, state = env.reset()
    steps = 0
    with torch.inference_mode():
        while steps < horizon:
            action, rmp_choice = act(obs, state)
            if choice is not None and rmp_choice is None:
                raise ValueError("the policy returned no RMP choice but the method records one")
            obs, state, _reward, term, trunc, info = env.step(action)
            if choice is not None:
                choice[steps].copy_(info.get("rmp_choice", rmp_choice))
            if "leg_contact" in info:
                if leg_contact is None:
                    leg_contact = torch.zeros(horizon, n, info["leg_contact"].shape[-1], dtype=torch.bool, device=device)
                leg_contact[steps].copy_(info["leg_contact"] > 0.5)
            com_error[steps].copy_(info["com_error"])
            terminated[steps].copy_(term)
            truncated[steps].copy_(trunc)
            ended |= term | trunc
            steps += 1
            if on_step is not None:
                on_step()
            if (steps >= limit or steps % CHECK_EVERY == 0) and bool(ended.all()):
                break
    out = {"com_error": com_error[:steps], "terminated": terminated[:steps], "truncated": truncated[:steps]}
    if choice is not None:
        out["rmp_choice"] = choice[:steps]
    if leg_contact is not None:
        out["leg_contact"] = leg_contact[:steps]
    return {k: v.cpu().numpy() for k, v in out.items()}


def evaluate(policy: Policy, *, episodes: int, device: str, seed: int, randomize: bool,
             batch_size: int | None = None, episode_seconds: float | None = None, progress: bool = False) -> dict:
    """Evaluate ``policy`` on ``episodes`` episodes; returns the evaluation record (not yet written).

    ``progress`` shows a bar on stderr, in control steps of all batches.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if batch_size is None:
        batch_size = default_batch_size(policy, episodes, device)
    if batch_size < 1:
        raise ValueError(f"batch size must be >= 1, got {batch_size}")
    batch_size = min(batch_size, episodes)
    torch.manual_seed(seed)
    env = make_eval_env(policy, num_envs=batch_size, device=device, seed=seed, randomize=randomize,
                        episode_seconds=episode_seconds)
    act = policy.make_act(env)
    record_choice = policy.method == "ours"
    batches = []
    rollout_seconds, control_steps = 0.0, 0
    batch_starts = range(0, episodes, batch_size)
    horizon = env.max_episode_length + EXTRA_STEPS
    with StepProgress(len(batch_starts) * horizon, f"evaluate {policy.train_config.task}/{policy.method}",
                      enabled=progress) as bar:
        for index, start in enumerate(batch_starts):
            count = min(batch_size, episodes - start)
            env.set_world_offset(start)  # world k of the evaluation gets the same randomisation in any batch size
            started = time.perf_counter()
            batch = rollout_first_episodes(env, act, record_choice, on_step=bar.step)  # ends with a copy to the host
            rollout_seconds += time.perf_counter() - started
            control_steps += batch["terminated"].shape[0]
            batches.append({k: v[:, :count] for k, v in batch.items()})
            bar.skip_to((index + 1) * horizon)  # a batch whose episodes all ended early
            bar.note(episodes=f"{start + count}/{episodes}")
    horizon = max(b["terminated"].shape[0] for b in batches)

    def stacked(key):  # batches may stop at different steps: pad the later steps (they are not alive)
        parts = []
        for b in batches:
            pad = horizon - b[key].shape[0]
            parts.append(np.concatenate([b[key], np.zeros((pad,) + b[key].shape[1:], b[key].dtype)]) if pad else b[key])
        return np.concatenate(parts, axis=1)

    has_contact = all("leg_contact" in b for b in batches)
    summary = summarize_episodes(stacked("com_error"), stacked("terminated"), stacked("truncated"),
                                 stacked("rmp_choice") if record_choice else None,
                                 leg_contact=stacked("leg_contact") if has_contact else None,
                                 penalised_legs=tuple(getattr(getattr(env, "task", None), "penalised_legs", ())))
    return build_record(
        summary, task=policy.train_config.task, method=policy.method, checkpoint=policy.checkpoint, seed=seed,
        device=device, randomization=randomize, control_dt=env.control_dt,
        max_episode_length=env.max_episode_length,
        extra={"batch_size": batch_size, "train_samples": policy.samples, "train_seed": policy.train_config.seed,
               "episode_seconds": env.max_episode_length * env.control_dt,
               "episode_seconds_override": episode_seconds is not None,
               "rollout_seconds": rollout_seconds, "control_steps": control_steps,
               "wall_s_per_control_step": rollout_seconds / control_steps,
               **(policy.record_extra() if policy.record_extra is not None else {})},
    )


def mpc_policy(task: str, device: str, seed: int, overrides: list[str]) -> Policy:
    """The sampling MPC as an evaluation policy; its record adds the planner settings and cost."""
    cfg = planner_overrides(planner_defaults(device), overrides)
    controllers = []

    def make_act(env):
        controllers.append(MPCController(env, cfg, seed=seed))
        return controllers[-1]

    def record_extra() -> dict:
        return {"planner": dataclasses.asdict(cfg), "planner_cost": controllers[-1].cost()}

    return Policy("mpc", mpc_train_config(task, device, seed, cfg), None, None, make_act, record_extra,
                  max_batch_size=max(1, cfg.max_planning_worlds // cfg.samples))


def default_output(policy: Policy, seed: int) -> Path:
    """<run>/eval/<checkpoint>_seed<K>.json next to a run's checkpoints/, else ./eval_<task>_<method>_seed<K>.json."""
    if policy.checkpoint is not None:
        checkpoint = Path(policy.checkpoint)
        run_dir = checkpoint.parent.parent if checkpoint.parent.name == "checkpoints" else checkpoint.parent
        return run_dir / "eval" / f"{checkpoint.stem}_seed{seed}.json"
    return Path(f"eval_{policy.train_config.task}_{policy.method}_seed{seed}.json")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[2],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", metavar="CKPT",
                        help="learner checkpoint (.pt), or a TorchScript policy from export_policy, to evaluate")
    source.add_argument("--policy", choices=(*SCRIPTED_POLICIES, "mpc"),
                        help="scripted policy, or the sampling MPC baseline, instead of a checkpoint")
    parser.add_argument("--task", choices=TASKS, help="task of a scripted --policy (a checkpoint brings its own)")
    parser.add_argument("--episodes", type=positive_int, default=300, help="episodes, one per world (default 300)")
    parser.add_argument("--device", help="cpu or cuda:N (default: cuda:0 if available, else cpu)")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="evaluation seed (default 0)")
    parser.add_argument("--no-randomization", action="store_true", help="switch domain randomisation off")
    parser.add_argument("--batch-size", type=positive_int,
                        help=f"worlds per batch (default: all episodes on CUDA, {CPU_BATCH} on the CPU)")
    parser.add_argument("--episode-seconds", type=positive_float,
                        help="override the task's time limit (smoke tests only; Table 1 uses the task's)")
    parser.add_argument("--mpc", action="append", default=[], metavar="KEY=VALUE",
                        help="planner setting of --policy mpc, repeatable (samples, horizon, knots, noise, "
                             "replan_every, ...; docs/MPC.md)")
    parser.add_argument("--out", metavar="FILE", help="evaluation JSON (default <run>/eval/<ckpt>_seed<K>.json)")
    add_overwrite_flag(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def default_batch_size(policy: Policy, episodes: int, device: str) -> int:
    """All episodes at once on CUDA, CPU_BATCH on the CPU, at most what the policy can plan for (the MPC)."""
    batch_size = episodes if device.startswith("cuda") else min(episodes, CPU_BATCH)
    return batch_size if policy.max_batch_size is None else min(batch_size, policy.max_batch_size)


@command(PROG, CheckpointError)
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    check_input(args.checkpoint, "--checkpoint", POLICY_INPUTS, "a training checkpoint or an exported TorchScript policy")
    device = check_device(args.device or default_device())
    if args.mpc and args.policy != "mpc":
        raise ValueError("--mpc settings need --policy mpc")
    if args.policy == "mpc":
        policy = mpc_policy(args.task or "walk4", device, args.seed, args.mpc)
    else:
        policy = policy_from_args(args.checkpoint, args.policy, args.task, device, args.seed)
    out = check_output(args.out or default_output(policy, args.seed), "--out", writes=EVALUATION_JSON,
                       suffixes=(".json",), overwrite=args.overwrite, inputs=[args.checkpoint])
    check_evaluate_size(policy.train_config, episodes=args.episodes, device=device,
                        batch_size=args.batch_size or default_batch_size(policy, args.episodes, device),
                        episode_seconds=args.episode_seconds)
    record = evaluate(policy, episodes=args.episodes, device=device, seed=args.seed,
                      randomize=not args.no_randomization, batch_size=args.batch_size,
                      episode_seconds=args.episode_seconds, progress=not args.no_progress)
    write_json_atomic(out, record)
    print(DETAIL_HEADER)
    print(detail_row(record))
    print(f"\nwritten {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
