"""The environment's per-world state as Warp structs, passed whole to the kernels.

Every field is an array indexed by world first, its shape following from its dimensions: [N], [N, 4] (legs,
LEGS order) or [N, 4, 3] (legs x joints HAA, HFE, KFE); `per_world_shape` says which. Allocation, resets of the
host copies, cloning into planning worlds, `get_state` snapshots and the torch views all iterate the structs'
fields (`Struct.vars`), so a new per-world field is one line here plus the kernel lines that use it.
`StepOutputs` holds what a step returns (not state: rewritten every step, never cloned).
"""

import warp as wp


@wp.struct
class EpisodeState:
    """What a reset draws for an episode (resets.py), and its clock."""

    episode_step: wp.array(dtype=int)  # control steps into the episode
    episode_count: wp.array(dtype=int)  # episodes started in this world (seeds the reset draws)
    target_origin: wp.array(dtype=wp.vec3)  # centre-of-mass target at t = 0, world frame
    target_heading: wp.array(dtype=wp.vec3)  # unit direction the target moves along
    stiffness_scale: wp.array(dtype=float)  # per-episode PD gain scales
    damping_scale: wp.array(dtype=float)
    joint_static_error: wp.array3d(dtype=float)  # per-episode joint-angle ratio error
    failure_step: wp.array(dtype=int)  # the episode's failure starts at this control step (failure tasks)
    failure_legs: wp.array2d(dtype=float)  # 1 for the legs that fail at failure_step; all 0: no failure


@wp.struct
class ActuationState:
    """The policy's actions and what the actuators made of them."""

    actions: wp.array3d(dtype=float)  # the policy's joint offsets
    choice: wp.array2d(dtype=int)  # the RMP each leg's agent chose (ours), overridden by action.choice ablations
    applied_choice: wp.array2d(dtype=int)  # the RMP each leg ran this step, kept through resets
    joint_target: wp.array3d(dtype=float)  # [rad]
    last_action: wp.array3d(dtype=float)  # clipped
    joint_error_scale: wp.array3d(dtype=float)  # 1 + static + dynamic ratio error


@wp.struct
class Measurements:
    """The simulated robot, measured after the physics (measurements.py)."""

    com: wp.array(dtype=wp.vec3)  # centre of mass, world frame
    com_vel: wp.array(dtype=wp.vec3)
    foot_contact: wp.array2d(dtype=float)  # 0 / 1
    leg_contact: wp.array2d(dtype=float)  # 0 / 1, any part of the leg
    thigh_contact: wp.array2d(dtype=float)  # 0 / 1, the thigh (its lower end is the knee): a kneeling leg
    trunk_lowest: wp.array(dtype=float)  # lowest point of the trunk shapes [m]
    diverged: wp.array(dtype=bool)


@wp.struct
class StepOutputs:
    """The reward and the episode's end of a step (rewards.py), kept through the auto-reset."""

    reward: wp.array2d(dtype=float)  # [N, 4]
    reward_terms: wp.array2d(dtype=float)  # [N, K] weighted terms summed over the legs, REWARD_TERMS order
    com_error: wp.array(dtype=wp.vec3)  # centre of mass minus its target, world frame
    com_target: wp.array(dtype=wp.vec3)
    foot_contact_out: wp.array2d(dtype=float)  # [N, 4] foot contact at the end of the step (before resets)
    leg_contact_out: wp.array2d(dtype=float)
    thigh_contact_out: wp.array2d(dtype=float)
    failed_legs_out: wp.array2d(dtype=float)  # [N, 4] 1 for the legs that had failed during the step
    terminated: wp.array(dtype=bool)
    truncated: wp.array(dtype=bool)
    done: wp.array(dtype=bool)  # a view of the solver's reset mask
    episode_length: wp.array(dtype=int)  # valid where done
    diverged_resets: wp.array(dtype=int)  # [1] worlds reset this step because they diverged


# the per-world state: what decides a world's next steps (cloned by the MPC, snapshot by get_state)
WORLD_STATE = (EpisodeState, ActuationState, Measurements)
STARTS_AT_ONE = frozenset({"stiffness_scale", "damping_scale", "joint_error_scale"})  # scales; every other field 0
# fields newer than some stored env snapshots (checkpoints): absent, they start at 0 (no failure, no thigh down)
ADDED_SINCE_SNAPSHOTS = frozenset(
    {"failure_step", "failure_legs", "failed_legs_out", "thigh_contact", "thigh_contact_out"}
)


@wp.func
def leg_failed(episode: EpisodeState, n: int, leg: int, step: int) -> float:
    """1.0 if world n's leg has failed by control step `step` of the episode (0-based), else 0.0."""
    if step >= episode.failure_step[n]:
        return episode.failure_legs[n, leg]
    return 0.0


def per_world_shape(field_type, num_worlds: int) -> tuple:
    """[N], [N, 4] or [N, 4, 3] for a per-world field of 1, 2 or 3 dimensions."""
    return (num_worlds, 4, 3)[: field_type.ndim]
