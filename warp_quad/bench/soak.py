"""soak test: the environment under extreme, non-finite and end-of-range inputs for a given time, then checks

    python -m warp_quad.bench soak --device cpu --minutes 20 --num-envs 64 [--phase-steps 500] [--seed 0]

The run is a sequence of phases, each a freshly built `ours` environment (new seed, so new per-world model
draws) with the PD-gain randomisation pinned at one end of its range (0.5, then 1.5, alternating) and every other
term at its full range. Every control step sends one of: ordinary actions (uniform in [-1, 1]), extreme ones
(uniform in +-1e4, far beyond sim.clip_actions), or, in bursts of 1-50 steps, actions with NaN / +inf / -inf in a
random subset of worlds and components; RMP choices are random valid ids. Now and then every world is reset.

After each phase it checks that every buffer of the environment (its own and the simulator state) is finite, that
the env's count of non-finite action components equals the number injected, and that the episode counter equals
the resets that happened (one per world per `reset()` plus one per finished episode). At the end it checks that the
process memory did not grow from the second phase on. Any exception is a crash; the exit status is 1 unless every
check passed and nothing crashed. The record (JSON) holds the minutes, worlds, steps, diverged resets, contact
overflows, crashes and every check.
"""

from __future__ import annotations

import argparse
import gc
import math
import time
import traceback
from pathlib import Path

import numpy as np
import torch

from warp_quad.utils.cli_args import add_device_argument, add_output_argument, add_seed_argument

EXTREME_ACTION = 1e4  # far beyond sim.clip_actions (100): the clip, not the policy, bounds the joint targets
BURST_STEPS = (1, 50)
BURST_PROBABILITY = 0.02  # per step, when no burst is running
ORDINARY_PROBABILITY = 0.6  # otherwise extreme actions
RESET_PROBABILITY = 0.005
GAIN_ENDS = ((0.5, 0.5), (1.5, 1.5))  # the paper's PD-gain range 0.5-1.5, one end per phase
MEMORY_GROWTH_LIMIT = 64 * 2**20  # bytes of resident memory a long run may gain after its first phase


def resident_bytes() -> int:
    """Resident set size of this process (Linux /proc), 0 where unavailable."""
    status = Path("/proc/self/status")
    if not status.is_file():
        return 0
    for line in status.read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    return 0


def make_phase_env(num_envs: int, device: str, seed: int, gains: tuple[float, float]):
    from warp_quad.env import QuadrupedEnv

    return QuadrupedEnv(
        num_envs=num_envs,
        device=device,
        seed=seed,
        action={"mode": "ours"},
        randomization={"enabled": True, "gain_scale_range": gains},
    )


def nonfinite_buffers(env) -> list[str]:
    """Names of the env's float buffers and simulator arrays that hold a NaN or an infinity (the `actions` buffer is
    left out: it holds what was sent, NaN bursts included)."""

    bad = [
        name
        for name, tensor in vars(env.views).items()
        if name != "actions" and tensor.dtype.is_floating_point and not bool(tensor.isfinite().all())
    ]
    for name, tensor in env.simulator_state().items():
        if not bool(tensor.isfinite().all()):
            bad.append(f"state.{name}")
    return bad


class ActionSource:
    """Random actions of the kinds the module docstring lists; counts the non-finite components it sends."""

    def __init__(self, env, rng: np.random.Generator, seed: int):
        self.env, self.rng = env, rng
        n, device = env.num_envs, env.device
        self.generator = torch.Generator(device=device)
        self.generator.manual_seed(seed)
        self.offsets = torch.zeros(n, 4, 3, device=device)
        self.choice = torch.zeros(n, 4, dtype=torch.long, device=device)
        self.injected_nonfinite = torch.zeros((), dtype=torch.int64, device=device)
        self.burst_left = 0
        self.num_choices = len(env.choice_names)
        self.nonfinite_values = torch.tensor([math.nan, math.inf, -math.inf], device=device)

    def next(self):
        gen = self.generator
        if self.burst_left == 0 and self.rng.random() < BURST_PROBABILITY:
            self.burst_left = int(self.rng.integers(BURST_STEPS[0], BURST_STEPS[1] + 1))
        if self.rng.random() < ORDINARY_PROBABILITY:
            self.offsets.uniform_(-1.0, 1.0, generator=gen)
        else:
            self.offsets.uniform_(-EXTREME_ACTION, EXTREME_ACTION, generator=gen)
        if self.burst_left > 0:
            self.burst_left -= 1
            fraction = float(self.rng.uniform(0.05, 1.0))
            hit = torch.rand(self.offsets.shape, generator=gen, device=self.offsets.device) < fraction
            kind = torch.randint(0, 3, self.offsets.shape, generator=gen, device=self.offsets.device)
            values = self.nonfinite_values[kind]
            self.offsets = torch.where(hit, values, self.offsets)
            self.injected_nonfinite += hit.sum()
        self.choice.random_(0, self.num_choices, generator=gen)
        return self.choice, self.offsets

    def start_with_burst(self):
        self.burst_left = BURST_STEPS[1]


def soak_phase(phase: int, num_envs: int, device: str, seed: int, steps: int) -> dict:
    """One phase of `steps` control steps (see the module docstring); returns its counts and checks."""
    gains = GAIN_ENDS[phase % len(GAIN_ENDS)]
    env = make_phase_env(num_envs, device, seed + phase, gains)
    rng = np.random.default_rng([seed, phase])
    source = ActionSource(env, rng, seed=seed * 1000 + phase)
    source.start_with_burst()  # every phase sees non-finite actions
    zeros = lambda: torch.zeros((), dtype=torch.int64, device=env.device)  # noqa: E731
    counted_nonfinite, diverged, overflows, finished = zeros(), zeros(), zeros(), zeros()
    env.reset()
    full_resets = 1
    taken = 0
    while taken < steps:
        if rng.random() < RESET_PROBABILITY:
            env.reset()
            full_resets += 1
        _obs, _state, _reward, terminated, truncated, info = env.step(source.next())
        counted_nonfinite += info["nonfinite_actions"].sum()
        diverged += info["diverged_resets"].sum()
        overflows += info["contact_overflow"].sum()
        finished += (terminated | truncated).sum()
        taken += 1
    episodes = int(env.views.episode_count.sum())
    counts = {
        key: int(value)
        for key, value in (
            ("injected_nonfinite_actions", source.injected_nonfinite),
            ("counted_nonfinite_actions", counted_nonfinite),
            ("diverged_resets", diverged),
            ("contact_overflows", overflows),
            ("finished_episodes", finished),
        )
    }
    bad_buffers = nonfinite_buffers(env)
    checks = {
        "buffers_finite": not bad_buffers,
        "nonfinite_actions_counted": counts["counted_nonfinite_actions"] == counts["injected_nonfinite_actions"],
        "episode_counter_adds_up": episodes == full_resets * num_envs + counts["finished_episodes"],
    }
    return {
        "phase": phase,
        "gain_scale_range": list(gains),
        "seed": seed + phase,
        "steps": taken,
        "full_resets": full_resets,
        "episode_counter": episodes,
        **counts,
        "nonfinite_buffers": bad_buffers,
        "checks": checks,
    }


def run(num_envs: int, device: str, minutes: float, phase_steps: int, seed: int) -> dict:
    start = time.monotonic()
    deadline = start + 60.0 * minutes
    phases, crashes, memory = [], [], []
    phase = 0
    while phase == 0 or time.monotonic() < deadline:  # whole phases: the last one may end after the deadline
        try:
            phases.append(soak_phase(phase, num_envs, device, seed, phase_steps))
        except Exception as error:  # a soak counts crashes instead of stopping at the first
            crashes.append(
                {
                    "phase": phase,
                    "error": f"{type(error).__name__}: {error}",
                    "where": traceback.format_exc().splitlines()[-3:],
                }
            )
        gc.collect()
        memory.append(resident_bytes())
        phase += 1
        if phases:
            last = phases[-1]
            print(
                f"phase {last['phase']}: {last['steps']} steps, diverged {last['diverged_resets']}, "
                f"contact overflows {last['contact_overflows']}, checks "
                f"{'ok' if all(last['checks'].values()) else last['checks']}",
                flush=True,
            )
    growth = (memory[-1] - min(memory[1:])) if len(memory) > 2 else 0
    steps = sum(p["steps"] for p in phases)
    totals = {
        key: sum(p[key] for p in phases)
        for key in (
            "injected_nonfinite_actions",
            "counted_nonfinite_actions",
            "diverged_resets",
            "contact_overflows",
            "finished_episodes",
            "full_resets",
        )
    }
    checks = {name: all(p["checks"][name] for p in phases) for name in (phases[0]["checks"] if phases else {})}
    checks["memory_did_not_grow"] = growth <= MEMORY_GROWTH_LIMIT
    checks["no_crashes"] = not crashes
    return {
        "minutes": (time.monotonic() - start) / 60.0,
        "num_envs": num_envs,
        "phases": len(phases) + len(crashes),
        "steps": steps,
        "env_steps": steps * num_envs,
        **totals,
        "crashes": len(crashes),
        "crash_details": crashes,
        "resident_bytes_after_each_phase": memory,
        "memory_growth_bytes": growth,
        "checks": checks,
        "phase_records": phases,
    }


def format_summary(record: dict) -> str:
    lines = [
        f"soaked {record['minutes']:.1f} min: {record['num_envs']} worlds, {record['phases']} phases, "
        f"{record['steps']} control steps ({record['env_steps']} env-steps)",
        f"non-finite action components: {record['injected_nonfinite_actions']} sent, "
        f"{record['counted_nonfinite_actions']} counted by the env",
        f"diverged resets {record['diverged_resets']}, contact overflows {record['contact_overflows']}, "
        f"finished episodes {record['finished_episodes']}, full resets {record['full_resets']}, "
        f"crashes {record['crashes']}",
        "resident memory after each phase [MiB]: "
        + ", ".join(f"{m / 2**20:.0f}" for m in record["resident_bytes_after_each_phase"]),
        "checks: " + ", ".join(f"{name} {'ok' if ok else 'FAILED'}" for name, ok in record["checks"].items()),
    ]
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_device_argument(parser, "cpu or cuda:N (default cpu)", default="cpu")
    parser.add_argument("--minutes", type=float, default=20.0, help="how long to soak (default 20)")
    parser.add_argument("--num-envs", type=int, default=64, help="worlds (default 64)")
    parser.add_argument("--phase-steps", type=int, default=500, help="control steps per phase (default 500)")
    add_seed_argument(parser, "seed of the first phase (default 0)", type=int)
    add_output_argument(parser, "JSON output path (default runs/bench/soak_<device>.json)")


def main(args: argparse.Namespace) -> int:
    from warp_quad.utils.atomic_io import check_output_file, write_json_atomic
    from warp_quad.utils.config import ConfigError
    from warp_quad.utils.devices import check_device
    from warp_quad.utils.provenance import device_name, git_commit

    try:
        device = check_device(args.device)
        if not (math.isfinite(args.minutes) and args.minutes > 0):
            raise ConfigError(f"--minutes must be a positive number, got {args.minutes!r}")
        if args.num_envs < 1 or args.phase_steps < 1 or args.seed < 0:
            raise ConfigError("--num-envs and --phase-steps must be positive, --seed non-negative")
        out = check_output_file(args.out or f"runs/bench/soak_{device.replace(':', '')}.json", "--out")
    except (ConfigError, ValueError) as err:
        raise SystemExit(f"bench soak: {err}") from None
    record = run(args.num_envs, device, args.minutes, args.phase_steps, args.seed)
    record = {
        "device": device,
        "device_name": device_name(device),
        "git": git_commit(),
        "seed": args.seed,
        "phase_steps": args.phase_steps,
        **record,
    }
    write_json_atomic(out, record)
    print(format_summary(record))
    print(f"written {out}")
    return 0 if all(record["checks"].values()) else 1
