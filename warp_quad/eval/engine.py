"""The evaluation engine: a policy's first episodes in batched worlds, and the Table 1 record they make.

`python -m warp_quad.evaluate`, `play --engine mujoco` (the Newton side of the sim-to-sim check) and
tools/eval_curve.py run policies through here: `rollout_first_episodes` is the rollout loop, `evaluate` the
batches, metrics and record, `mpc_policy` the sampling MPC as a policy, `default_output` where a record goes.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from warp_quad.eval.failures import failure_metrics
from warp_quad.eval.metrics import summarize_episodes
from warp_quad.eval.progress import StepProgress
from warp_quad.eval.record import build_record
from warp_quad.eval.rollout import Policy, make_eval_env, policy_from_args
from warp_quad.mpc.config import apply_overrides as planner_overrides
from warp_quad.mpc.config import check_task as check_planner_task
from warp_quad.mpc.config import for_device as planner_defaults
from warp_quad.mpc.controller import MPCController, mpc_env_config

EXTRA_STEPS = 4  # steps past the time limit allowed for the env to report its time-outs
CHECK_EVERY = 50  # steps between host-side checks whether every world's first episode has ended
CPU_BATCH = 32
CONTACTS = ("leg_contact", "thigh_contact")  # [N, 4] per-step contacts of the env's info, kept as bools
FAILURE_SCHEDULE = ("failure_step", "failure_legs")  # what a reset drew for the failure tasks, read once per batch


def rollout_first_episodes(
    env,
    act,
    record_choice: bool,
    on_step=None,
    *,
    initial=None,
    keep: tuple[str, ...] = (),
    snapshots: dict[str, Callable[[], np.ndarray]] | None = None,
    at_reset: dict[str, Callable[[], np.ndarray]] | None = None,
    extra_steps: int = EXTRA_STEPS,
    check_every: int = CHECK_EVERY,
) -> dict[str, np.ndarray]:
    """Run every world until its first episode ends; per-step records [T, N, ...] as numpy arrays.

    The one rollout loop of the evaluations: the Newton env (evaluate, tools/eval_curve.py, the MPC) and the MuJoCo
    engine of the sim-to-sim check (whose step returns no reward), which passes ``initial`` to its reset.
    The RMP choice recorded is the one the env applied (`info["rmp_choice"]`, which differs from the policy's
    under an `action.choice` override) when the env reports it; leg contacts are recorded when it reports them,
    and the info entries named in ``keep`` as they are. ``snapshots`` (name -> function) are host arrays taken
    after the reset and after every step ([T + 1, ...]); ``at_reset`` (name -> function) host arrays taken once,
    after the reset (what the reset drew, such as a failure schedule).

    Records stay on the env's device during the rollout (preallocated, one device copy per step); the host syncs
    only every ``check_every`` steps and from the time limit on, to see whether every world's first episode has
    ended; the env gets ``extra_steps`` past its time limit to report its time-outs.
    """
    n, limit = env.num_envs, env.max_episode_length
    horizon = limit + extra_steps
    device = env.device
    com_error = torch.zeros(horizon, n, 3, device=device)
    terminated = torch.zeros(horizon, n, dtype=torch.bool, device=device)
    truncated = torch.zeros(horizon, n, dtype=torch.bool, device=device)
    choice = torch.zeros(horizon, n, env.num_agents, dtype=torch.int8, device=device) if record_choice else None
    contacts: dict[str, torch.Tensor] = {}  # CONTACTS the env reports, as bools
    kept: dict[str, torch.Tensor] = {}
    taken = {name: [] for name in snapshots or {}}
    ended = torch.zeros(n, dtype=torch.bool, device=device)
    obs, state = env.reset() if initial is None else env.reset(initial)
    for name, take in (snapshots or {}).items():
        taken[name].append(take())
    drawn = {name: take() for name, take in (at_reset or {}).items()}
    steps = 0
    with torch.inference_mode():
        while steps < horizon:
            action, rmp_choice = act(obs, state)
            if choice is not None and rmp_choice is None:
                raise ValueError("the policy returned no RMP choice but the method records one")
            obs, state, *_reward, term, trunc, info = env.step(action)
            if choice is not None:
                choice[steps].copy_(info.get("rmp_choice", rmp_choice))
            for name in CONTACTS:
                if name in info:
                    if name not in contacts:
                        contacts[name] = torch.zeros(horizon, n, info[name].shape[-1], dtype=torch.bool, device=device)
                    contacts[name][steps].copy_(info[name] > 0.5)
            for name in keep:
                if name not in kept:
                    kept[name] = torch.zeros((horizon, *info[name].shape), dtype=info[name].dtype, device=device)
                kept[name][steps].copy_(info[name])
            for name, take in (snapshots or {}).items():
                taken[name].append(take())
            com_error[steps].copy_(info["com_error"])
            terminated[steps].copy_(term)
            truncated[steps].copy_(trunc)
            ended |= term | trunc
            steps += 1
            if on_step is not None:
                on_step()
            if (steps >= limit or steps % check_every == 0) and bool(ended.all()):
                break
    out = {"com_error": com_error[:steps], "terminated": terminated[:steps], "truncated": truncated[:steps]}
    if choice is not None:
        out["rmp_choice"] = choice[:steps]
    out.update({name: values[:steps] for name, values in contacts.items()})
    out.update({name: values[:steps] for name, values in kept.items()})
    records = {k: v.cpu().numpy() for k, v in out.items()}
    records.update({name: np.stack(values) for name, values in taken.items()})
    records.update(drawn)
    return records


def evaluate(
    policy: Policy,
    *,
    episodes: int,
    device: str,
    seed: int,
    randomize: bool,
    batch_size: int | None = None,
    episode_seconds: float | None = None,
    progress: bool = False,
) -> dict:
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
    env = make_eval_env(
        policy, num_envs=batch_size, device=device, seed=seed, randomize=randomize, episode_seconds=episode_seconds
    )
    act = policy.make_act(env)
    record_choice = policy.records_choice
    failing = env.task.failure_mode != "none"
    schedule = {name: (lambda name=name: getattr(env.views, name).cpu().numpy().copy()) for name in FAILURE_SCHEDULE}
    batches = []
    rollout_seconds, control_steps = 0.0, 0
    batch_starts = range(0, episodes, batch_size)
    horizon = env.max_episode_length + EXTRA_STEPS
    with StepProgress(len(batch_starts) * horizon, f"evaluate {policy.task}/{policy.method}", enabled=progress) as bar:
        for index, start in enumerate(batch_starts):
            count = min(batch_size, episodes - start)
            env.set_world_offset(start)  # world k of the evaluation gets the same randomisation in any batch size
            started = time.perf_counter()
            batch = rollout_first_episodes(  # ends with a copy to the host
                env, act, record_choice, on_step=bar.step, at_reset=schedule if failing else None
            )
            rollout_seconds += time.perf_counter() - started
            control_steps += batch["terminated"].shape[0]
            batches.append({k: v[:count] if k in FAILURE_SCHEDULE else v[:, :count] for k, v in batch.items()})
            bar.skip_to((index + 1) * horizon)  # a batch whose episodes all ended early
            bar.note(episodes=f"{start + count}/{episodes}")
    horizon = max(b["terminated"].shape[0] for b in batches)

    def stacked(key):  # batches may stop at different steps: pad the later steps (they are not alive)
        parts = []
        for b in batches:
            pad = horizon - b[key].shape[0]
            parts.append(np.concatenate([b[key], np.zeros((pad,) + b[key].shape[1:], b[key].dtype)]) if pad else b[key])
        return np.concatenate(parts, axis=1)

    def every_batch(key):
        return stacked(key) if all(key in b for b in batches) else None

    summary = summarize_episodes(
        stacked("com_error"),
        stacked("terminated"),
        stacked("truncated"),
        stacked("rmp_choice") if record_choice else None,
        leg_contact=every_batch("leg_contact"),
        penalised_legs=tuple(getattr(getattr(env, "task", None), "penalised_legs", ())),
        thigh_contact=every_batch("thigh_contact"),
    )
    failure = None
    if failing:
        failure = failure_metrics(
            com_error=stacked("com_error"),
            terminated=stacked("terminated"),
            truncated=stacked("truncated"),
            leg_contact=stacked("leg_contact"),
            failure_step=np.concatenate([b["failure_step"] for b in batches]),
            failure_legs=np.concatenate([b["failure_legs"] for b in batches]),
            control_dt=env.control_dt,
            mode=env.task.failure_mode,
            window=env.task.failure_window,
        )
    return build_record(
        summary,
        failure=failure,
        task=policy.task,
        method=policy.method,
        checkpoint=policy.checkpoint,
        seed=seed,
        device=device,
        randomization=randomize,
        control_dt=env.control_dt,
        max_episode_length=env.max_episode_length,
        extra={
            "batch_size": batch_size,
            "train_samples": policy.samples,
            "train_seed": policy.train_seed,
            "episode_seconds": env.max_episode_length * env.control_dt,
            "episode_seconds_override": episode_seconds is not None,
            "rollout_seconds": rollout_seconds,
            "control_steps": control_steps,
            "wall_s_per_control_step": rollout_seconds / control_steps,
            **(policy.record_extra() if policy.record_extra is not None else {}),
        },
    )


def mpc_policy(task: str, device: str, seed: int, overrides: list[str]) -> Policy:
    """The sampling MPC as an evaluation policy; its record adds the planner settings and cost."""
    cfg = planner_overrides(planner_defaults(device), overrides)
    env_config = mpc_env_config(task, seed, cfg)
    check_planner_task(cfg, env_config.task.posture_axis)
    controllers = []

    def make_act(env):
        controllers.append(MPCController(env, cfg, seed=seed))
        return controllers[-1]

    def record_extra() -> dict:
        return {"planner": dataclasses.asdict(cfg), "planner_cost": controllers[-1].cost()}

    return Policy(
        "mpc",
        env_config,
        None,
        None,
        make_act,
        record_extra,
        max_batch_size=max(1, cfg.max_planning_worlds // cfg.samples),
    )


def default_output(policy: Policy, seed: int) -> Path:
    """<run>/eval/<checkpoint>_seed<K>.json next to a run's checkpoints/, else ./eval_<task>_<method>_seed<K>.json."""
    if policy.checkpoint is not None:
        checkpoint = Path(policy.checkpoint)
        run_dir = checkpoint.parent.parent if checkpoint.parent.name == "checkpoints" else checkpoint.parent
        return run_dir / "eval" / f"{checkpoint.stem}_seed{seed}.json"
    return Path(f"eval_{policy.task}_{policy.method}_seed{seed}.json")


def default_batch_size(policy: Policy, episodes: int, device: str) -> int:
    """All episodes at once on CUDA, CPU_BATCH on the CPU, at most what the policy can plan for (the MPC)."""
    batch_size = episodes if device.startswith("cuda") else min(episodes, CPU_BATCH)
    return batch_size if policy.max_batch_size is None else min(batch_size, policy.max_batch_size)


def command_policy(
    checkpoint: str | None,
    scripted: str | None,
    task: str | None,
    device: str,
    seed: int,
    mpc: list[str] = (),
    sample_actions: str | None = None,
) -> Policy:
    """The policy an evaluate command line names: a checkpoint (deterministic, or with `sample_actions` drawn), a
    scripted policy, or the MPC with its settings."""
    if mpc and scripted != "mpc":
        raise ValueError("--mpc settings need --policy mpc")
    if sample_actions is not None and checkpoint is None:
        raise ValueError("--sample-actions needs --checkpoint (a scripted policy or the MPC has no distribution)")
    if scripted == "mpc":
        return mpc_policy(task or "walk4", device, seed, list(mpc))
    return policy_from_args(checkpoint, scripted, task, device, seed, sample_actions)
