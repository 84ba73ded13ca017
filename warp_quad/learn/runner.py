"""The learn loop: rollouts, updates, checkpoints, resume; the metrics rows go to `learn.logger`.

Run directory layout:

    <run_dir>/config.yaml        the resolved TrainConfig (python -m warp_quad.train --config it repeats the run)
    <run_dir>/run_info.yaml      derived facts: env dims, learner agents, agent-id input, code revision, versions
    <run_dir>/metrics.csv        one row per iteration (samples, wall time, samples/s, episode stats, losses ...)
    <run_dir>/events.out.tfevents.*   the same metrics for TensorBoard
    <run_dir>/checkpoints/iter_NNNNNN.pt, latest.pt

"samples" are environment samples: world control steps summed over worlds (T * N per iteration, times the
number of ranks in data-parallel training), the x-axis of the paper's Figure 4.

Data-parallel training (learn/distributed.py): every rank runs a Runner on its own env with a `RankGroup`;
metrics are reduced over ranks, and only rank 0 writes the run directory. A checkpoint is written by rank 0
and holds every rank's own part (RNGs, env state, observations, episode counters): the top-level entries are
rank 0's, "rank_states" those of ranks 1..R-1.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import os
import platform
import random
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from warp_quad.learn.checkpoint import (
    CheckpointError,
    capture_rng_state,
    load_checkpoint,
    restore_rng_state,
    save_checkpoint,
)
from warp_quad.learn.config import TrainConfig, complete_stored_config, config_to_yaml, lookup
from warp_quad.learn.distributed import RankGroup, flat_parameters, rank_seed, to_host
from warp_quad.learn.episodes import EpisodeTracker
from warp_quad.learn.logger import TrainingLogger, write_run_files
from warp_quad.learn.mappo import MAPPO
from warp_quad.learn.methods import method_view
from warp_quad.learn.networks import agent_id_column, build_policy, complete_policy_spec, policy_spec
from warp_quad.learn.run_dir import check_run_dir
from warp_quad.utils.atomic_io import copy_file_atomic, remove_orphaned_temp_files
from warp_quad.utils.provenance import git_revision

# step sums reported as totals per iteration; every other sum is reported as a mean per sample
ITERATION_TOTALS = ("diverged_resets", "nonfinite_actions", "invalid_choices", "contact_overflows")
# env faults (per-world counts in the env's info, docs/ENVIRONMENT.md "Faults"): metric name, info key, warning
FAULT_COUNTS = {
    "nonfinite_actions": (
        "nonfinite_actions",
        "the policy sent non-finite actions (NaN / inf joint offsets); the env applied them as 0",
    ),
    "invalid_choices": (
        "invalid_choices",
        "the policy sent RMP choice ids outside [0, num_choices); the env clamped them",
    ),
    "contact_overflows": (
        "contact_overflow",
        "the simulator's contact buffers overflowed, so contacts were dropped; raise env.sim.nconmax / env.sim.njmax",
    ),
}


def seed_everything(seed: int) -> None:
    """Seed python's random, numpy's global RNG and torch (CPU and CUDA)."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


class Runner:
    """Trains the learner on `env` (any object following the protocol in docs/LEARNER.md)."""

    def __init__(self, env, cfg: TrainConfig, run_dir: str | os.PathLike | None = None, ranks: RankGroup | None = None):
        cfg.validate()
        self.ranks = ranks  # None: one process
        self.world_size = 1 if ranks is None else ranks.world_size
        self.is_writer = ranks is None or ranks.is_writer
        self.run_dir = Path(run_dir if run_dir is not None else cfg.resolved_run_dir())
        cfg = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, run_dir=str(self.run_dir)))
        self.env = env
        self.cfg = cfg
        self.device = torch.device(getattr(env, "device", cfg.env.device))
        if int(env.num_envs) != cfg.env.num_envs:
            raise ValueError(
                f"environment has {env.num_envs} worlds but the config says env.num_envs={cfg.env.num_envs}"
            )
        self.num_envs = cfg.env.num_envs
        self.view = method_view(cfg.run.method, env, cfg.learner.reward_mode, cfg.learner.num_choices)
        if self.device.type == "cpu" and cfg.run.torch_threads > 0:
            torch.set_num_threads(cfg.run.torch_threads)
        seed_everything(cfg.env.seed if ranks is None else rank_seed(cfg.env.seed, ranks.rank))

        obs, state = env.reset()
        self._check_env_tensors(obs, state)
        self.env_obs_agent_id_column = agent_id_column(obs)
        self.append_agent_id = self._decide_agent_id(self.view.actor_obs(obs, state))
        self.policy_spec = policy_spec(cfg.learner, self.view, self.append_agent_id)
        self.policy = build_policy(self.policy_spec, self.device)
        self.alg = MAPPO(self.policy, cfg.learner, self.num_envs, self.device, ranks=ranks)

        self.obs, self.state = obs, state  # env views; replaced every step
        self.episodes = EpisodeTracker(self.num_envs, cfg.run.episode_window, self.device, ranks=ranks)
        self.iteration = 0
        self.samples = 0
        self.wall_time = 0.0
        self.checkpoint_count, self.checkpoint_seconds = 0, 0.0  # this process's saves, outside wall_time
        self.last_metrics: dict[str, float] = {}
        self.choice_names = list(getattr(env, "choice_names", [f"choice{k}" for k in range(self.view.num_choices)]))
        self.agent_names = list(getattr(env, "agent_names", [f"agent{a}" for a in range(int(env.num_agents))]))
        self.resumed_from: Path | None = None  # the checkpoint `load` continued from
        self.resume_history: list[dict] = []  # every resume of this run: iteration, samples, checkpoint, worlds
        self.stop_reason: str | None = None  # set by request_stop: learn() ends after the current iteration
        self._warned_faults: set[str] = set()  # env fault kinds already warned about (once per run)

    # ------------------------------------------------------------------------------ setup helpers

    def _check_env_tensors(self, obs: torch.Tensor, state: torch.Tensor) -> None:
        n, a, d, s = self.num_envs, int(self.env.num_agents), int(self.env.obs_dim), int(self.env.state_dim)
        if tuple(obs.shape) != (n, a, d):
            raise ValueError(
                f"env.reset() returned obs of shape {tuple(obs.shape)}, expected [num_envs, num_agents, "
                f"obs_dim] = {[n, a, d]}"
            )
        if tuple(state.shape) != (n, s):
            raise ValueError(
                f"env.reset() returned state of shape {tuple(state.shape)}, expected [num_envs, state_dim] = {[n, s]}"
            )
        if obs.device != self.device or state.device != self.device:
            raise ValueError(f"env tensors are on {obs.device}/{state.device}, env.device is {self.device}")

    def _decide_agent_id(self, actor_obs: torch.Tensor) -> bool:
        mode = self.cfg.learner.agent_id_input
        if mode == "always":
            return True
        if mode == "never" or self.view.num_agents == 1 or not self.cfg.learner.share_actor_parameters:
            return False
        return agent_id_column(actor_obs) is None  # "auto": a shared actor must know which agent it drives

    @property
    def samples_per_iteration(self) -> int:
        """World control steps of one iteration, summed over every rank's worlds."""
        return self.cfg.learner.num_steps_per_env * self.num_envs * self.world_size

    def _sum_over_ranks(self, values: torch.Tensor) -> torch.Tensor:
        return values if self.ranks is None else self.ranks.sum_(values)

    # ------------------------------------------------------------------------------ one iteration

    def _track_step(self, sums: dict[str, torch.Tensor], reward, terminated, truncated, info) -> None:
        """Episode and reward statistics on the device (no host sync per step)."""
        team_reward = reward.sum(dim=-1)  # [N]
        self.episodes.record_step(team_reward, terminated, truncated)
        terms = {"mean_reward": team_reward, **{f"reward_{k}": v for k, v in info.get("reward_terms", {}).items()}}
        if "diverged_resets" in info:  # worlds the env reset because their simulation diverged
            terms["diverged_resets"] = info["diverged_resets"]
        for metric, (key, _warning) in FAULT_COUNTS.items():
            if key in info:  # worlds (or action components) hit by the fault this step
                terms[metric] = info[key] != 0 if metric == "contact_overflows" else info[key]
        for key, value in terms.items():
            if key not in sums:
                sums[key] = torch.zeros((), dtype=torch.float64, device=self.device)
            sums[key] += value.sum()

    def rollout(self) -> dict[str, torch.Tensor]:
        """Collect one rollout of T steps into the storage and compute its returns; returns reward sums."""
        sums: dict[str, torch.Tensor] = {}
        view = self.view
        with torch.inference_mode():
            for _ in range(self.cfg.learner.num_steps_per_env):
                choice, action = self.alg.act(view.actor_obs(self.obs, self.state), self.state)
                obs, state, reward, terminated, truncated, info = self.env.step(view.env_actions(choice, action))
                self.alg.process_env_step(view.agent_rewards(reward), terminated, truncated, info.get("terminal_state"))
                self._track_step(sums, reward, terminated, truncated, info)
                self.obs, self.state = obs, state
            self.alg.compute_returns(self.state)
        return sums

    def _choice_fractions(self) -> dict[str, float]:
        choices = self.alg.storage.choices
        if choices is None:
            return {}
        k = self.view.num_choices
        fraction = torch.nn.functional.one_hot(choices, k).float().mean(dim=(0, 1))  # [A, K]
        if self.ranks is not None:
            self.ranks.mean_(fraction)
        per_choice = fraction.mean(dim=0).tolist()
        per_agent = fraction.tolist()
        out = {f"rmp_frac_{self.choice_names[j]}": per_choice[j] for j in range(k)}
        for a in range(self.view.num_agents):
            for j in range(k):
                out[f"rmp_frac_{self.choice_names[j]}_{self.agent_names[a]}"] = per_agent[a][j]
        return out

    def iterate(self) -> dict[str, float]:
        """One rollout + update; returns this iteration's metrics row."""
        start = time.perf_counter()
        reward_sums = self.rollout()
        storage = self.alg.storage
        reward_sums["nonfinite_inputs"] = (~torch.isfinite(storage.actor_inputs)).sum() + (
            ~torch.isfinite(storage.critic_inputs)
        ).sum()
        reward_sums["nonfinite_rewards"] = (~torch.isfinite(storage.rewards)).sum()
        names = list(reward_sums)
        # sums over every rank (so every rank also stops on the same non-finite value); one host read
        reward_values = dict(
            zip(names, self._sum_over_ranks(torch.stack([reward_sums[n].double() for n in names])).tolist())
        )
        rollout_time = time.perf_counter() - start
        for name in ("nonfinite_inputs", "nonfinite_rewards"):
            if reward_values.pop(name) > 0:
                what = "observations/states" if name == "nonfinite_inputs" else "rewards"
                raise FloatingPointError(
                    f"iteration {self.iteration + 1}: the environment returned NaN or infinite {what}; "
                    "the learner stops before they reach the networks"
                )
        self._warn_about_faults(reward_values)
        choice_fractions = self._choice_fractions()  # before update() clears the storage
        entropy_weight = self.alg.set_training_samples(self.samples + self.samples_per_iteration)
        losses = self.alg.update()
        update_time = time.perf_counter() - start - rollout_time

        self.iteration += 1
        self.samples += self.samples_per_iteration
        iteration_time = rollout_time + update_time
        self.wall_time += iteration_time
        steps = self.samples_per_iteration
        row: dict[str, float] = {
            "iteration": self.iteration,
            "samples": self.samples,
            "wall_time": self.wall_time,
            "samples_per_s": steps / iteration_time,
            "rollout_time": rollout_time,
            "update_time": update_time,
            **self.episodes.summary(),
            **{name: value if name in ITERATION_TOTALS else value / steps for name, value in reward_values.items()},
        }
        row.update(losses)
        if self.cfg.learner.entropy_decay_samples > 0:
            row["entropy_coef_continuous"] = entropy_weight
        row.update(choice_fractions)
        self.last_metrics = row
        return row

    def _warn_about_faults(self, totals: dict[str, float]) -> None:
        """One warning per kind of env fault per run, the first time it shows in an iteration's totals."""
        for metric, (_key, warning) in FAULT_COUNTS.items():
            if totals.get(metric, 0) > 0 and metric not in self._warned_faults:
                self._warned_faults.add(metric)
                warnings.warn(
                    f"iteration {self.iteration + 1}: {warning} ({int(totals[metric])} this iteration; "
                    f"counted in metrics.csv as {metric}; warned once)",
                    stacklevel=3,
                )

    # ------------------------------------------------------------------------------ learn loop

    def request_stop(self, reason: str) -> None:
        """Make learn() end after the iteration in progress, with a checkpoint (safe to call from a signal handler)."""
        self.stop_reason = reason

    def _stop_requested(self) -> bool:
        """Whether learn() stops now; with several ranks all of them stop at the same iteration if any was asked to."""
        if self.ranks is None:
            return self.stop_reason is not None
        asked = torch.tensor([0.0 if self.stop_reason is None else 1.0], device=self.device)
        if float(self.ranks.sum_(asked)[0]) == 0.0:
            return False
        self.stop_reason = self.stop_reason or "a stop request on another rank"
        return True

    def learn(self, max_samples: int | None = None) -> dict[str, float]:
        """Train until `max_samples` environment samples (default cfg.run.max_samples) or a request_stop; returns the
        last row. A checkpoint is always written at the end."""
        max_samples = self.cfg.run.max_samples if max_samples is None else max_samples
        saved_at = -1
        if self.is_writer:
            check_run_dir(self.run_dir, self.resumed_from)
            for directory in (self.run_dir, self.run_dir / "checkpoints"):
                for orphan in remove_orphaned_temp_files(directory):
                    warnings.warn(f"removed {orphan}, left behind by a killed training process", stacklevel=2)
            write_run_files(self.run_dir, config_to_yaml(self.cfg), self.run_info())
            logs = TrainingLogger(
                self.run_dir,
                iteration=self.iteration,
                samples=self.samples,
                max_samples=max_samples,
                progress=self.cfg.run.progress,
                description=f"{self.cfg.env.task.name}/{self.cfg.run.method}",
            )
        else:
            logs = contextlib.nullcontext()
        with logs as logger:
            while self.samples < max_samples and not self._stop_requested():
                row = self.iterate()
                if logger is not None:
                    logger.log(row)
                if self.iteration % self.cfg.learner.save_interval == 0:
                    self.save()
                    saved_at = self.iteration
            if saved_at != self.iteration:
                self.save()
        return self.last_metrics

    def run_info(self) -> dict[str, Any]:
        """Facts derived from the config and the env, written to run_info.yaml beside config.yaml."""
        return {
            "env": type(self.env).__name__,
            "env_num_agents": int(self.env.num_agents),
            "env_obs_dim": int(self.env.obs_dim),
            "env_state_dim": int(self.env.state_dim),
            "env_obs_agent_id_column": self.env_obs_agent_id_column,
            "learner_agents": self.view.num_agents,
            "actor_input_dim": self.policy.actor.in_dim,
            "num_choices": self.view.num_choices,
            "action_dim": self.view.action_dim,
            "appended_agent_id": self.append_agent_id,
            "team_reward": self.view.team_reward,
            "samples_per_iteration": self.samples_per_iteration,
            "resumes": self.resume_history,
            "world_size": self.world_size,
            "device": str(self.device),
            "code_revision": git_revision(),
            "torch": str(torch.__version__),
            "python": platform.python_version(),
        }

    # ------------------------------------------------------------------------------ checkpoints

    def rank_state(self) -> dict[str, Any]:
        """What this rank alone holds: its RNG streams, its env's state, its observations and episode counters."""
        return {
            "rng": capture_rng_state(),
            "env_state": self.env.get_state() if hasattr(self.env, "get_state") else None,
            "runner": {"obs": self.obs.clone(), "state": self.state.clone(), "episodes": self.episodes.state_dict()},
        }

    def checkpoint_payload(self) -> dict[str, Any] | None:
        """The checkpoint's contents; with several ranks a collective, and None on the ranks other than 0."""
        own_state = self.rank_state()
        rank_states = []
        if self.ranks is not None:
            if not self.ranks.all_ranks_equal(flat_parameters(self.policy, self.alg.value_normalizer)):
                raise RuntimeError(
                    f"iteration {self.iteration}: the ranks' policies differ; data-parallel training lost sync"
                )
            gathered = self.ranks.gather_to_writer(to_host(own_state) if self.ranks.rank else None)
            if not self.is_writer:
                return None
            rank_states = gathered[1:]
        return {
            "config": self.cfg.to_dict(),
            "iteration": self.iteration,
            "samples": self.samples,
            "wall_time": self.wall_time,
            "world_size": self.world_size,
            "policy_spec": self.policy_spec.to_dict(),
            "method_view": dict(vars(self.view)),
            "algorithm": self.alg.state_dict(),
            **own_state,
            "rank_states": rank_states,
            "resume_history": self.resume_history,
        }

    def save(self, path: str | os.PathLike | None = None) -> Path | None:
        """Checkpoint to `path` (default <run_dir>/checkpoints/iter_NNNNNN.pt, also copied to latest.pt).

        With several ranks every rank must call it; rank 0 writes and the others return None.
        """
        started = time.perf_counter()
        payload = self.checkpoint_payload()
        if payload is None:
            return None
        if path is not None:
            written = save_checkpoint(path, payload)
        else:  # serialised once (the env snapshot is tens of MB at 8,192 worlds), latest.pt a copy of the file
            directory = self.run_dir / "checkpoints"
            written = save_checkpoint(directory / f"iter_{self.iteration:06d}.pt", payload)
            copy_file_atomic(written, directory / "latest.pt")
        self.checkpoint_count += 1
        self.checkpoint_seconds += time.perf_counter() - started
        return written

    def load(self, path: str | os.PathLike) -> None:
        """Continue from a checkpoint: learner, RNGs, counters, and the env's state when it can be restored.

        With env.get_state()/set_state() the run continues bit-exactly; without them the envs are reset
        (episodes in progress restart), with a warning.
        """
        payload = load_checkpoint(path, map_location=self.device)
        if "exported_from" in payload:
            raise CheckpointError(
                f"checkpoint {str(path)!r} is an exported policy (no optimiser or run state): evaluate "
                f"it, or resume from the checkpoint it came from, {payload['exported_from']!r}"
            )
        if complete_policy_spec(payload.get("policy_spec") or {}) != self.policy_spec.to_dict():
            raise CheckpointError(
                f"checkpoint {str(path)!r} holds a different policy ({payload.get('policy_spec')}) than this "
                f"run builds ({self.policy_spec.to_dict()})"
            )
        stored, ours = complete_stored_config(payload["config"]), self.cfg.to_dict()
        for keys in (("run", "method"), ("env", "task", "name"), ("env", "num_envs")):
            saved_value, own_value = lookup(stored, keys), lookup(ours, keys)
            if saved_value != own_value:
                raise CheckpointError(
                    f"checkpoint {str(path)!r} was trained with {'.'.join(keys)}={saved_value!r}, this "
                    f"run has {'.'.join(keys)}={own_value!r}"
                )
        self.alg.load_state_dict(payload["algorithm"])
        self.iteration = int(payload["iteration"])
        self.samples = int(payload["samples"])
        self.wall_time = float(payload.get("wall_time", 0.0))
        saved_world_size = int(payload.get("world_size", 1))
        if saved_world_size != self.world_size:
            if self.is_writer:
                warnings.warn(
                    f"checkpoint {str(path)!r} was written by {saved_world_size} process(es), this run has "
                    f"{self.world_size}: the learner continues from it (policy, optimiser, normalisers, learning "
                    f"rate, sample and iteration counts) with {self.samples_per_iteration} samples per iteration, "
                    "but every world is reset and the episode statistics restart, so the run does not continue "
                    "bit-exactly",
                    stacklevel=2,
                )
            self.obs, self.state = self.env.reset()
            self.episodes = EpisodeTracker(self.num_envs, self.cfg.run.episode_window, self.device, ranks=self.ranks)
            self._record_resume(path, payload, worlds="reset: another number of processes")
            return
        rank = 0 if self.ranks is None else self.ranks.rank
        if rank > 0 and len(payload.get("rank_states", [])) != self.world_size - 1:
            raise CheckpointError(
                f"checkpoint {str(path)!r} says world_size={saved_world_size} but lacks the ranks' own states"
            )
        own_state = payload if rank == 0 else payload["rank_states"][rank - 1]
        runner_state = own_state["runner"]
        if own_state.get("env_state") is not None and hasattr(self.env, "set_state"):
            try:
                self.env.set_state(own_state["env_state"])
            except (ValueError, KeyError, TypeError) as e:
                raise CheckpointError(
                    f"checkpoint {str(path)!r}: the environment cannot restore its saved state: {e}"
                ) from None
            self.obs = runner_state["obs"].to(self.device)
            self.state = runner_state["state"].to(self.device)
            self.episodes.load_state_dict(runner_state["episodes"])
            worlds = "restored"
        else:
            why = (
                "the checkpoint holds no environment state (a learner checkpoint)"
                if own_state.get("env_state") is None
                else "the environment cannot restore its state (no get_state/set_state)"
            )
            warnings.warn(
                f"{why}: resuming with freshly reset worlds, so the run continues from the checkpoint's learner but "
                "not bit-exactly",
                stacklevel=2,
            )
            self.obs, self.state = self.env.reset()
            self.episodes.load_state_dict(runner_state["episodes"])
            self.episodes.restart_episodes()
            worlds = "reset: no environment state"
        restore_rng_state(own_state["rng"])
        self.resumed_from = Path(path)
        self._record_resume(path, payload, worlds)

    def _record_resume(self, path, payload: dict, worlds: str) -> None:
        """Append this resume to the run's history (kept in its checkpoints and written to run_info.yaml)."""
        self.resume_history = [
            *payload.get("resume_history", []),
            {
                "iteration": self.iteration,
                "samples": self.samples,
                "checkpoint": str(path),
                "worlds": worlds,
                "code_revision": git_revision(),  # a run resumed across leases may change code between its parts
                "utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            },
        ]
