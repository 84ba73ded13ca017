"""Masked resets: new initial pose, centre-of-mass target and per-episode randomisation for selected worlds."""

import warp as wp

from warp_quad.kernels.env.params import Robot
from warp_quad.kernels.env.world_state import ActuationState, EpisodeState


@wp.struct
class ResetParams:
    seed: int
    world_offset: int  # global index of world 0 (batched evaluation)
    spawn_height: float
    position_radius: float  # 0 disables
    yaw_low: float
    yaw_high: float
    randomize_yaw: int
    gain_low: float
    gain_high: float
    randomize_gains: int
    joint_static_error: float
    target_height: float
    com_offset: wp.vec3  # robot centre of mass in the trunk frame, standing pose
    failure_count: int  # legs that fail per episode; 0: no failure
    failure_candidates: wp.vec4  # 1 for the legs that may fail
    failure_start: float  # [s] window of the failure time
    failure_end: float
    control_dt: float  # [s]


@wp.kernel
def reset_worlds(
    robot: Robot,
    params: ResetParams,
    mask: wp.array(dtype=bool),
    # outputs
    joint_q: wp.array(dtype=float),
    joint_qd: wp.array(dtype=float),
    episode: EpisodeState,  # every field written (episode_count also read)
    actuation: ActuationState,  # joint_target, last_action, choice
):
    n = wp.tid()
    if not mask[n]:
        return
    count = episode.episode_count[n]
    episode.episode_count[n] = count + 1
    episode.episode_step[n] = 0
    # keyed by (seed, episode of this world, global world index): independent of the batch size
    rng = wp.rand_init(params.seed + 7919 * count, params.world_offset + n)

    radius = params.position_radius * wp.sqrt(wp.randf(rng))
    bearing = wp.randf(rng, 0.0, 2.0 * wp.pi)
    x = radius * wp.cos(bearing)
    y = radius * wp.sin(bearing)
    yaw = float(0.0)
    if params.randomize_yaw != 0:
        yaw = wp.randf(rng, params.yaw_low, params.yaw_high)
    rot = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), yaw)

    c = n * robot.coords_per_world + robot.root_coord
    joint_q[c + 0] = x
    joint_q[c + 1] = y
    joint_q[c + 2] = params.spawn_height
    joint_q[c + 3] = rot[0]
    joint_q[c + 4] = rot[1]
    joint_q[c + 5] = rot[2]
    joint_q[c + 6] = rot[3]
    for k in range(6):
        joint_qd[n * robot.dofs_per_world + robot.root_dof + k] = 0.0
    for leg in range(4):
        actuation.choice[n, leg] = 0
        for j in range(3):
            joint_q[n * robot.coords_per_world + robot.leg_coord[leg, j]] = robot.default_q[leg, j]
            joint_qd[n * robot.dofs_per_world + robot.leg_dof[leg, j]] = 0.0
            actuation.joint_target[n, leg, j] = robot.default_q[leg, j]
            actuation.last_action[n, leg, j] = 0.0
            error = float(0.0)
            if params.joint_static_error > 0.0:
                error = wp.randf(rng, -params.joint_static_error, params.joint_static_error)
            episode.joint_static_error[n, leg, j] = error

    com_xy = wp.vec3(x, y, 0.0) + wp.quat_rotate(rot, params.com_offset)
    episode.target_origin[n] = wp.vec3(com_xy[0], com_xy[1], params.target_height)
    episode.target_heading[n] = wp.quat_rotate(rot, wp.vec3(1.0, 0.0, 0.0))

    kp = float(1.0)
    kd = float(1.0)
    if params.randomize_gains != 0:
        kp = wp.randf(rng, params.gain_low, params.gain_high)
        kd = wp.randf(rng, params.gain_low, params.gain_high)
    episode.stiffness_scale[n] = kp
    episode.damping_scale[n] = kd
    if params.failure_count > 0:  # drawn last: the other draws stay those of a task without failures
        draw_failure(params, rng, n, episode)


@wp.func
def draw_failure(params: ResetParams, rng: wp.uint32, n: int, episode: EpisodeState):
    """The episode's failure: a step uniform in the window and failure_count legs drawn without replacement."""
    seconds = wp.randf(rng, params.failure_start, params.failure_end)
    episode.failure_step[n] = int(wp.round(seconds / params.control_dt))
    left = int(0)
    for leg in range(4):
        episode.failure_legs[n, leg] = 0.0
        if params.failure_candidates[leg] > 0.0:
            left += 1
    for _k in range(params.failure_count):
        pick = int(wp.randi(rng, 0, left))  # the pick-th leg still available
        for leg in range(4):
            if params.failure_candidates[leg] > 0.0 and episode.failure_legs[n, leg] == 0.0:
                if pick == 0:
                    episode.failure_legs[n, leg] = 1.0
                pick -= 1
        left -= 1
