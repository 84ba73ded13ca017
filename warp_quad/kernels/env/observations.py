"""Per-agent observations and the centralised critic state.

Agent (leg) observation, obs_dim = 36:
    0-18   trunk features (below)
    19-21  the leg's joint positions minus the standing pose [rad]
    22-24  the leg's joint velocities [rad/s]
    25-27  the leg's last continuous action
    28     the leg's last RMP choice (0 target, 1 collision)
    29     the leg's foot contact (0 / 1)
    30     1 if the task penalises this leg touching the ground
    31-34  one-hot leg id (LF, RF, LH, RH)
    35     episode phase t / T (the gap term decays with t)
Trunk features, all in the trunk frame: projected gravity (3), linear velocity (3), angular velocity (3),
centre-of-mass target minus centre of mass (3), target velocity (3), trunk height [m] (1), target posture axis (3).
Critic state, state_dim = 68: trunk features (19), the 12 joint positions minus the standing pose, the 12 joint
velocities, the 12 last continuous actions, the 4 last RMP choices, the 4 foot contacts, the 4 penalised flags, phase.
"""

import warp as wp

from warp_quad.kernels.env.rewards import com_target_at

TRUNK_DIM = wp.constant(19)
OBS_DIM = 36
STATE_DIM = 68


@wp.func
def write_vec3(out: wp.array(dtype=float), offset: int, v: wp.vec3):
    out[offset + 0] = v[0]
    out[offset + 1] = v[1]
    out[offset + 2] = v[2]


@wp.func
def write_trunk_features(
    out: wp.array(dtype=float),
    offset: int,
    X: wp.transform,
    twist: wp.spatial_vector,
    com: wp.vec3,
    target: wp.vec3,
    target_velocity: wp.vec3,
    posture_axis: wp.vec3,
):
    q = wp.transform_get_rotation(X)
    write_vec3(out, offset + 0, wp.quat_rotate_inv(q, wp.vec3(0.0, 0.0, -1.0)))
    write_vec3(out, offset + 3, wp.quat_rotate_inv(q, wp.spatial_top(twist)))
    write_vec3(out, offset + 6, wp.quat_rotate_inv(q, wp.spatial_bottom(twist)))
    write_vec3(out, offset + 9, wp.quat_rotate_inv(q, target - com))
    write_vec3(out, offset + 12, wp.quat_rotate_inv(q, target_velocity))
    out[offset + 15] = wp.transform_get_translation(X)[2]
    write_vec3(out, offset + 16, wp.quat_rotate_inv(q, posture_axis))


@wp.kernel
def compute_observations(
    joint_q: wp.array(dtype=float),
    joint_qd: wp.array(dtype=float),
    leg_coord: wp.array2d(dtype=int),
    leg_dof: wp.array2d(dtype=int),
    coords_per_world: int,
    dofs_per_world: int,
    default_q: wp.array2d(dtype=float),
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    bodies_per_world: int,
    base_body: int,
    com: wp.array(dtype=wp.vec3),
    foot_contact: wp.array2d(dtype=float),
    diverged: wp.array(dtype=bool),
    target_origin: wp.array(dtype=wp.vec3),
    target_heading: wp.array(dtype=wp.vec3),
    target_speed: float,
    control_dt: float,
    posture_axis: wp.vec3,
    penalised: wp.array(dtype=float),
    episode_step: wp.array(dtype=int),
    max_episode_steps: int,
    last_action: wp.array3d(dtype=float),
    last_choice: wp.array2d(dtype=int),
    mask: wp.array(dtype=bool),
    only_masked: int,
    obs_dim: int,
    state_dim: int,
    # outputs (flat views of [N, 4, obs_dim] and [N, state_dim])
    obs: wp.array(dtype=float),
    state: wp.array(dtype=float),
):
    n = wp.tid()
    if only_masked != 0 and not mask[n]:
        return
    s0 = n * state_dim
    if diverged[n]:
        # never hand non-finite numbers to the learner; the world is being reset
        for k in range(state_dim):
            state[s0 + k] = 0.0
        for k in range(4 * obs_dim):
            obs[n * 4 * obs_dim + k] = 0.0
        return

    X = body_q[n * bodies_per_world + base_body]
    twist = body_qd[n * bodies_per_world + base_body]
    seconds = float(episode_step[n]) * control_dt
    target = com_target_at(target_origin[n], target_heading[n], target_speed, seconds)
    target_velocity = target_heading[n] * target_speed
    phase = float(episode_step[n]) / float(max_episode_steps)

    write_trunk_features(state, s0, X, twist, com[n], target, target_velocity, posture_axis)
    for leg in range(4):
        o0 = (n * 4 + leg) * obs_dim
        write_trunk_features(obs, o0, X, twist, com[n], target, target_velocity, posture_axis)
        for j in range(3):
            q = joint_q[n * coords_per_world + leg_coord[leg, j]] - default_q[leg, j]
            qd = joint_qd[n * dofs_per_world + leg_dof[leg, j]]
            a = last_action[n, leg, j]
            obs[o0 + TRUNK_DIM + j] = q
            obs[o0 + TRUNK_DIM + 3 + j] = qd
            obs[o0 + TRUNK_DIM + 6 + j] = a
            state[s0 + TRUNK_DIM + leg * 3 + j] = q
            state[s0 + TRUNK_DIM + 12 + leg * 3 + j] = qd
            state[s0 + TRUNK_DIM + 24 + leg * 3 + j] = a
        choice = float(last_choice[n, leg])
        obs[o0 + TRUNK_DIM + 9] = choice
        obs[o0 + TRUNK_DIM + 10] = foot_contact[n, leg]
        obs[o0 + TRUNK_DIM + 11] = penalised[leg]
        for k in range(4):
            obs[o0 + TRUNK_DIM + 12 + k] = wp.where(k == leg, 1.0, 0.0)
        obs[o0 + TRUNK_DIM + 16] = phase
        state[s0 + TRUNK_DIM + 36 + leg] = choice
        state[s0 + TRUNK_DIM + 40 + leg] = foot_contact[n, leg]
        state[s0 + TRUNK_DIM + 44 + leg] = penalised[leg]
    state[s0 + TRUNK_DIM + 48] = phase
