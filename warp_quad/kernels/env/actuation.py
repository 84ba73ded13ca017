"""Actions to joint targets, and the PD law that turns targets into joint torques every physics step."""

import warp as wp

from warp_quad.kernels.env.rewards import com_target_at


@wp.kernel
def joint_targets_from_offsets(
    actions: wp.array3d(dtype=float),  # [N, 4, 3] policy output
    rmp_dq: wp.array2d(dtype=wp.vec3),  # [N, 4] RMP joint-target correction (zeros without the RMP layer)
    default_q: wp.array2d(dtype=float),  # [4, 3]
    action_scale: float,
    clip_actions: float,
    seed: int,
    world_offset: int,
    step_counter: wp.array(dtype=int),  # [1] control steps taken, seeds the dynamic joint error
    joint_static_error: wp.array3d(dtype=float),  # [N, 4, 3]
    joint_dynamic_error: float,
    # outputs
    joint_target: wp.array3d(dtype=float),  # [N, 4, 3]
    last_action: wp.array3d(dtype=float),  # [N, 4, 3]
    joint_error_scale: wp.array3d(dtype=float),  # [N, 4, 3] 1 + static + dynamic ratio error
):
    n, leg, j = wp.tid()
    a = wp.clamp(actions[n, leg, j], -clip_actions, clip_actions)
    last_action[n, leg, j] = a
    joint_target[n, leg, j] = default_q[leg, j] + action_scale * a + rmp_dq[n, leg][j]
    dynamic = float(0.0)
    if joint_dynamic_error > 0.0:
        flat = ((world_offset + n) * 4 + leg) * 3 + j
        rng = wp.rand_init(seed + 104729 * step_counter[0], flat)
        dynamic = wp.randf(rng, -joint_dynamic_error, joint_dynamic_error)
    joint_error_scale[n, leg, j] = 1.0 + joint_static_error[n, leg, j] + dynamic


@wp.kernel
def pd_torques(
    joint_q: wp.array(dtype=float),
    joint_qd: wp.array(dtype=float),
    leg_coord: wp.array2d(dtype=int),  # [4, 3] coordinate index inside a world
    leg_dof: wp.array2d(dtype=int),  # [4, 3] dof index inside a world
    coords_per_world: int,
    dofs_per_world: int,
    joint_target: wp.array3d(dtype=float),
    joint_error_scale: wp.array3d(dtype=float),
    stiffness: float,
    damping: float,
    stiffness_scale: wp.array(dtype=float),  # [N]
    damping_scale: wp.array(dtype=float),  # [N]
    effort_limit: float,
    joint_f: wp.array(dtype=float),
):
    n, leg, j = wp.tid()
    q = joint_q[n * coords_per_world + leg_coord[leg, j]] * joint_error_scale[n, leg, j]
    dof = n * dofs_per_world + leg_dof[leg, j]
    qd = joint_qd[dof]
    kp = stiffness * stiffness_scale[n]
    kd = damping * damping_scale[n]
    tau = kp * (joint_target[n, leg, j] - q) - kd * qd
    joint_f[dof] = wp.clamp(tau, -effort_limit, effort_limit)


@wp.kernel
def advance_counter(counter: wp.array(dtype=int)):
    counter[0] = counter[0] + 1


@wp.kernel
def gather_leg_rmp_inputs(
    joint_q: wp.array(dtype=float),
    joint_qd: wp.array(dtype=float),
    leg_coord: wp.array2d(dtype=int),
    leg_dof: wp.array2d(dtype=int),
    coords_per_world: int,
    dofs_per_world: int,
    body_q: wp.array(dtype=wp.transform),
    bodies_per_world: int,
    base_body: int,
    com: wp.array(dtype=wp.vec3),
    target_origin: wp.array(dtype=wp.vec3),
    target_heading: wp.array(dtype=wp.vec3),
    target_speed: float,
    control_dt: float,
    episode_step: wp.array(dtype=int),
    # outputs
    leg_q: wp.array2d(dtype=wp.vec3),  # [N, 4]
    leg_qd: wp.array2d(dtype=wp.vec3),
    com_trunk: wp.array(dtype=wp.vec3),  # [N] centre of mass in the trunk frame
    com_target_trunk: wp.array(dtype=wp.vec3),  # [N] its target in the trunk frame
):
    n = wp.tid()
    for leg in range(4):
        c = n * coords_per_world
        d = n * dofs_per_world
        leg_q[n, leg] = wp.vec3(joint_q[c + leg_coord[leg, 0]], joint_q[c + leg_coord[leg, 1]], joint_q[c + leg_coord[leg, 2]])
        leg_qd[n, leg] = wp.vec3(joint_qd[d + leg_dof[leg, 0]], joint_qd[d + leg_dof[leg, 1]], joint_qd[d + leg_dof[leg, 2]])
    X = body_q[n * bodies_per_world + base_body]
    target = com_target_at(target_origin[n], target_heading[n], target_speed, float(episode_step[n]) * control_dt)
    com_trunk[n] = wp.transform_point(wp.transform_inverse(X), com[n])
    com_target_trunk[n] = wp.transform_point(wp.transform_inverse(X), target)
