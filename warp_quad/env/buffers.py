"""Every Warp array the control step reads or writes, allocated once per environment, and their torch views.

Shapes for N worlds; legs are LF, RF, LH, RH and joints HAA, HFE, KFE. `TorchViews` holds a `wp.to_torch` view of
each buffer under the same name (same storage, made once).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import warp as wp

from warp_quad.kernels.env.observations import OBS_DIM, STATE_DIM


@dataclass
class EnvBuffers:
    # actions and actuation
    actions: wp.array  # [N, 4, 3] float, the policy's joint offsets
    choice: wp.array  # [N, 4] int, the RMP each leg's agent chose (ours), overridden by action.choice ablations
    applied_choice: wp.array  # [N, 4] int, the RMP each leg ran this step, kept through resets
    joint_target: wp.array  # [N, 4, 3] float [rad]
    last_action: wp.array  # [N, 4, 3] float, clipped
    joint_static_error: wp.array  # [N, 4, 3] float, per-episode ratio error
    joint_error_scale: wp.array  # [N, 4, 3] float, 1 + static + dynamic ratio error
    stiffness_scale: wp.array  # [N] float, per-episode PD gain scales
    damping_scale: wp.array  # [N] float
    step_counter: wp.array  # [1] int, control steps taken (seeds the dynamic joint error)
    # measurements
    com: wp.array  # [N] vec3, centre of mass, world frame
    com_vel: wp.array  # [N] vec3
    foot_contact: wp.array  # [N, 4] float 0 / 1
    leg_contact: wp.array  # [N, 4] float 0 / 1, any part of the leg
    trunk_lowest: wp.array  # [N] float, lowest point of the trunk shapes [m]
    diverged: wp.array  # [N] bool
    # episode
    target_origin: wp.array  # [N] vec3, centre-of-mass target at t = 0
    target_heading: wp.array  # [N] vec3, unit direction the target moves along
    episode_step: wp.array  # [N] int
    episode_count: wp.array  # [N] int, episodes started per world (seeds the reset draws)
    # outputs of a step
    obs: wp.array  # [N, 4, OBS_DIM] float
    state: wp.array  # [N, STATE_DIM] float
    terminal_obs: wp.array  # [N, 4, OBS_DIM] float, before the auto-reset
    terminal_state: wp.array  # [N, STATE_DIM] float
    reward: wp.array  # [N, 4] float
    reward_terms: wp.array  # [N, K] float, REWARD_TERMS order
    com_error: wp.array  # [N] vec3
    com_target: wp.array  # [N] vec3
    foot_contact_out: wp.array  # [N, 4] float, foot contact at the end of the step (before resets)
    leg_contact_out: wp.array  # [N, 4] float, leg contact at the end of the step (before resets)
    terminated: wp.array  # [N] bool
    truncated: wp.array  # [N] bool
    episode_length: wp.array  # [N] int, valid where done
    diverged_resets: wp.array  # [1] int, worlds reset this step because they diverged
    # faults of a step, per world (docs/ENVIRONMENT.md, "Faults")
    nonfinite_actions: wp.array  # [N] int, NaN / inf action components this step (applied as 0)
    invalid_choices: wp.array  # [N] int, RMP choice ids outside [0, K) this step (CUDA: clamped; the CPU refuses them)
    contact_overflow: wp.array  # [N] int, the solver's capacity-overflow bits of this step's substeps (0: none)
    # world masks: views of the solver's masks (`done_mask`, `all_worlds_mask`: N + 1 entries, the last for
    # Newton's global entities, always False)
    done: wp.array  # [N] bool
    all_worlds: wp.array  # [N] bool, all True
    done_mask: wp.array
    all_worlds_mask: wp.array

    @classmethod
    def allocate(cls, num_envs: int, num_reward_terms: int) -> EnvBuffers:
        n = num_envs
        f32 = lambda *shape: wp.zeros(shape, dtype=float)  # noqa: E731
        vec3 = lambda: wp.zeros(n, dtype=wp.vec3)  # noqa: E731
        done_mask = wp.zeros(n + 1, dtype=bool)
        all_worlds = np.ones(n + 1, dtype=bool)
        all_worlds[-1] = False
        all_worlds_mask = wp.array(all_worlds, dtype=bool)
        return cls(
            actions=f32(n, 4, 3), choice=wp.zeros((n, 4), dtype=int), applied_choice=wp.zeros((n, 4), dtype=int),
            joint_target=f32(n, 4, 3), last_action=f32(n, 4, 3),
            joint_static_error=f32(n, 4, 3), joint_error_scale=wp.ones((n, 4, 3), dtype=float),
            stiffness_scale=wp.ones(n, dtype=float), damping_scale=wp.ones(n, dtype=float),
            step_counter=wp.zeros(1, dtype=int),
            com=vec3(), com_vel=vec3(), foot_contact=f32(n, 4), leg_contact=f32(n, 4), trunk_lowest=f32(n),
            diverged=wp.zeros(n, dtype=bool),
            target_origin=vec3(), target_heading=vec3(), episode_step=wp.zeros(n, dtype=int),
            episode_count=wp.zeros(n, dtype=int),
            obs=f32(n, 4, OBS_DIM), state=f32(n, STATE_DIM), terminal_obs=f32(n, 4, OBS_DIM),
            terminal_state=f32(n, STATE_DIM), reward=f32(n, 4), reward_terms=f32(n, num_reward_terms),
            com_error=vec3(), com_target=vec3(), foot_contact_out=f32(n, 4), leg_contact_out=f32(n, 4), terminated=wp.zeros(n, dtype=bool),
            truncated=wp.zeros(n, dtype=bool), episode_length=wp.zeros(n, dtype=int),
            diverged_resets=wp.zeros(1, dtype=int),
            nonfinite_actions=wp.zeros(n, dtype=int), invalid_choices=wp.zeros(n, dtype=int),
            contact_overflow=wp.zeros(n, dtype=int),
            done=done_mask[:n], all_worlds=all_worlds_mask[:n], done_mask=done_mask, all_worlds_mask=all_worlds_mask,
        )

    def snapshot_arrays(self) -> dict[str, wp.array]:
        """The arrays a `get_state` snapshot holds, by name (the masks' [N] views are left out: they alias)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("done", "all_worlds")}


class TorchViews:
    """A torch view of every buffer of an `EnvBuffers`, under the buffer's name."""

    def __init__(self, buffers: EnvBuffers):
        for f in dataclasses.fields(buffers):
            setattr(self, f.name, wp.to_torch(getattr(buffers, f.name)))
