"""The paper's reward and the episode's end, per world.

R = gamma_r^t * sum_legs r_gap + r_angle - w_c * sum_{penalised legs} C_leg, with
r_gap = exp(-(|dx| + |dy| + |dz|)) of the centre of mass minus its target and r_angle = exp(-psi) of the angle
between the trunk's posture axis and world z. Agent (leg) i receives gamma_r^t r_gap + r_angle / 4 - w_c C_i, so
the four agents' rewards add up to R.
"""

import warp as wp


@wp.func
def com_target_at(origin: wp.vec3, heading: wp.vec3, speed: float, seconds: float) -> wp.vec3:
    return origin + heading * (speed * seconds)


@wp.func
def posture_angle(base_rot: wp.quat, posture_axis: wp.vec3) -> float:
    axis = wp.quat_rotate(base_rot, posture_axis)
    return wp.acos(wp.clamp(axis[2], -1.0, 1.0))


@wp.kernel
def rewards_and_terminations(
    body_q: wp.array(dtype=wp.transform),
    bodies_per_world: int,
    base_body: int,
    com: wp.array(dtype=wp.vec3),
    leg_contact: wp.array2d(dtype=float),
    foot_contact: wp.array2d(dtype=float),
    trunk_lowest: wp.array(dtype=float),
    diverged: wp.array(dtype=bool),
    target_origin: wp.array(dtype=wp.vec3),
    target_heading: wp.array(dtype=wp.vec3),
    target_speed: float,
    control_dt: float,
    posture_axis: wp.vec3,
    penalised: wp.array(dtype=float),  # [4] 1 for penalised legs
    gap_decay: float,
    contact_weight: float,
    contact_height: float,
    min_base_height: float,
    max_tilt: float,
    end_on_penalised_contact: int,  # 1: a penalised leg touching the ground ends the episode as a fall
    max_episode_steps: int,
    # in/out
    episode_step: wp.array(dtype=int),
    # outputs
    reward: wp.array2d(dtype=float),  # [N, 4]
    gap_term: wp.array(dtype=float),
    angle_term: wp.array(dtype=float),
    contact_term: wp.array(dtype=float),
    com_error: wp.array(dtype=wp.vec3),  # centre of mass minus target, world frame
    com_target: wp.array(dtype=wp.vec3),  # the target, world frame
    foot_contact_out: wp.array2d(dtype=float),
    leg_contact_out: wp.array2d(dtype=float),  # [N, 4] this step's leg contact, kept through the reset
    terminated: wp.array(dtype=bool),
    truncated: wp.array(dtype=bool),
    done: wp.array(dtype=bool),
    episode_length: wp.array(dtype=int),
    diverged_count: wp.array(dtype=int),  # [1] worlds reset for diverging this step
):
    n = wp.tid()
    t = episode_step[n] + 1
    episode_step[n] = t
    for leg in range(4):
        foot_contact_out[n, leg] = foot_contact[n, leg]
        leg_contact_out[n, leg] = leg_contact[n, leg]

    if diverged[n]:
        # A diverging world ends here with no reward; nothing of it reaches the learner.
        for leg in range(4):
            reward[n, leg] = 0.0
        gap_term[n] = 0.0
        angle_term[n] = 0.0
        contact_term[n] = 0.0
        com_error[n] = wp.vec3(0.0)
        com_target[n] = wp.vec3(0.0)
        terminated[n] = True
        truncated[n] = False
        done[n] = True
        episode_length[n] = t
        wp.atomic_add(diverged_count, 0, 1)
        return

    X = body_q[n * bodies_per_world + base_body]
    base_pos = wp.transform_get_translation(X)
    target = com_target_at(target_origin[n], target_heading[n], target_speed, float(t) * control_dt)
    err = com[n] - target
    com_error[n] = err
    com_target[n] = target
    gap = wp.exp(-(wp.abs(err[0]) + wp.abs(err[1]) + wp.abs(err[2])))
    psi = posture_angle(wp.transform_get_rotation(X), posture_axis)
    angle = wp.exp(-psi)
    weight = wp.pow(gap_decay, float(t))

    penalty_sum = float(0.0)
    for leg in range(4):
        c = leg_contact[n, leg] * penalised[leg]
        penalty_sum += c
        reward[n, leg] = weight * gap + 0.25 * angle - contact_weight * c
    gap_term[n] = 4.0 * weight * gap
    angle_term[n] = angle
    contact_term[n] = -contact_weight * penalty_sum

    fell = trunk_lowest[n] < contact_height or base_pos[2] < min_base_height
    if max_tilt > 0.0 and psi > max_tilt:
        fell = True
    if end_on_penalised_contact != 0 and penalty_sum > 0.0:
        fell = True
    timed_out = t >= max_episode_steps
    terminated[n] = fell
    truncated[n] = timed_out and not fell
    done[n] = fell or timed_out
    episode_length[n] = t
