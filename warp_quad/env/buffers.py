"""Every Warp array the control step reads or writes, allocated once per environment, and their torch views.

The per-world state is three Warp structs (`kernels/env/world_state.py`: episode, actuation, measurements), the
step's outputs a fourth, allocated field by field from their declarations; the observations, the fault counters,
the step counter and the world masks are plain arrays. Every array keeps its name (the structs' field names are
unique): `arrays()` lists them all, and `TorchViews` holds a `wp.to_torch` view of each under that name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from warp_quad.kernels.env.world_state import (
    STARTS_AT_ONE,
    WORLD_STATE,
    ActuationState,
    EpisodeState,
    Measurements,
    StepOutputs,
    per_world_shape,
)


def struct_arrays(struct, instance) -> dict[str, wp.array]:
    """The fields of `instance`, a `struct` (a Warp struct type), by name in declaration order."""
    return {name: getattr(instance, name) for name in struct.vars}


def allocate_world_state(struct, num_worlds: int):
    """A `struct` instance (one of WORLD_STATE) with every field allocated per world, 0 or (scales) 1."""
    instance = struct()
    for name, var in struct.vars.items():
        make = wp.ones if name in STARTS_AT_ONE else wp.zeros
        setattr(instance, name, make(per_world_shape(var.type, num_worlds), dtype=var.type.dtype))
    return instance


@dataclass
class EnvBuffers:
    # the per-world state: what decides a world's next steps (cloned, snapshot)
    episode: EpisodeState
    actuation: ActuationState
    measured: Measurements
    step_counter: wp.array  # [1] int, control steps taken (seeds the dynamic joint error)
    # outputs of a step
    out: StepOutputs
    obs: wp.array  # [N, 4, obs_dim] float
    state: wp.array  # [N, state_dim] float
    terminal_obs: wp.array  # [N, 4, obs_dim] float, before the auto-reset
    terminal_state: wp.array  # [N, state_dim] float
    # faults of a step, per world (docs/ENVIRONMENT.md, "Faults")
    nonfinite_actions: wp.array  # [N] int, NaN / inf action components this step (applied as 0)
    invalid_choices: wp.array  # [N] int, RMP choice ids outside [0, K) this step (CUDA: clamped; the CPU refuses them)
    contact_overflow: wp.array  # [N] int, the solver's capacity-overflow bits of this step's substeps (0: none)
    # world masks of N + 1 entries (the solver's; the last for Newton's global entities, always False), and the
    # [N] views the kernels read: `out.done` is the view of `done_mask`
    done_mask: wp.array
    all_worlds_mask: wp.array
    all_worlds: wp.array  # [N] bool, all True

    @classmethod
    def allocate(cls, num_envs: int, num_reward_terms: int, obs_dim: int, state_dim: int) -> EnvBuffers:
        n = num_envs
        f32 = lambda *shape: wp.zeros(shape, dtype=float)  # noqa: E731
        done_mask = wp.zeros(n + 1, dtype=bool)
        all_worlds = np.ones(n + 1, dtype=bool)
        all_worlds[-1] = False
        all_worlds_mask = wp.array(all_worlds, dtype=bool)
        out = StepOutputs()
        out.reward, out.reward_terms = f32(n, 4), f32(n, num_reward_terms)
        out.com_error, out.com_target = wp.zeros(n, dtype=wp.vec3), wp.zeros(n, dtype=wp.vec3)
        out.foot_contact_out, out.leg_contact_out, out.failed_legs_out = f32(n, 4), f32(n, 4), f32(n, 4)
        out.thigh_contact_out = f32(n, 4)
        out.terminated, out.truncated = wp.zeros(n, dtype=bool), wp.zeros(n, dtype=bool)
        out.done = done_mask[:n]
        out.episode_length, out.diverged_resets = wp.zeros(n, dtype=int), wp.zeros(1, dtype=int)
        episode, actuation, measured = (allocate_world_state(struct, n) for struct in WORLD_STATE)
        return cls(
            episode=episode,
            actuation=actuation,
            measured=measured,
            step_counter=wp.zeros(1, dtype=int),
            out=out,
            obs=f32(n, 4, obs_dim),
            state=f32(n, state_dim),
            terminal_obs=f32(n, 4, obs_dim),
            terminal_state=f32(n, state_dim),
            nonfinite_actions=wp.zeros(n, dtype=int),
            invalid_choices=wp.zeros(n, dtype=int),
            contact_overflow=wp.zeros(n, dtype=int),
            done_mask=done_mask,
            all_worlds_mask=all_worlds_mask,
            all_worlds=all_worlds_mask[:n],
        )

    def world_state(self) -> dict[str, wp.array]:
        """Every field of the per-world state structs, by name: what a clone of a world copies."""
        instances = (self.episode, self.actuation, self.measured)  # WORLD_STATE order
        return {
            name: array
            for struct, instance in zip(WORLD_STATE, instances)
            for name, array in struct_arrays(struct, instance).items()
        }

    def arrays(self) -> dict[str, wp.array]:
        """Every buffer by name, the structs' fields included (the masks' [N] views too: `done`, `all_worlds`)."""
        named = {**self.world_state(), **struct_arrays(StepOutputs, self.out)}
        for name in (
            "step_counter",
            "obs",
            "state",
            "terminal_obs",
            "terminal_state",
            "nonfinite_actions",
            "invalid_choices",
            "contact_overflow",
            "done_mask",
            "all_worlds_mask",
            "all_worlds",
        ):
            named[name] = getattr(self, name)
        return named

    def snapshot_arrays(self) -> dict[str, wp.array]:
        """The arrays a `get_state` snapshot holds, by name (the masks' [N] views are left out: they alias)."""
        return {name: array for name, array in self.arrays().items() if name not in ("done", "all_worlds")}


class TorchViews:
    """A torch view of every buffer of an `EnvBuffers`, under the buffer's name."""

    def __init__(self, buffers: EnvBuffers):
        for name, array in buffers.arrays().items():
            setattr(self, name, wp.to_torch(array))
