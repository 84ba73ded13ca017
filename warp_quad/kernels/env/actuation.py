"""Actions to joint targets, the PD law that turns targets into joint torques every physics step, and the
gather of each leg's state for the RMP action layer."""

import warp as wp

from warp_quad.kernels.env.params import ActuationParams, Robot, TaskParams
from warp_quad.kernels.env.rewards import com_target_at
from warp_quad.kernels.env.world_state import ActuationState, EpisodeState, Measurements, leg_failed


@wp.kernel
def joint_targets_from_offsets(
    robot: Robot,
    act: ActuationParams,
    joint_correction: wp.array2d(dtype=wp.vec3),  # [N, 4] RMP joint-target correction (zeros without the RMP layer)
    step_counter: wp.array(dtype=int),  # [1] control steps taken, seeds the dynamic joint error
    episode: EpisodeState,  # joint_static_error
    # in: actions; out: joint_target, last_action, joint_error_scale
    actuation: ActuationState,
    nonfinite_actions: wp.array(dtype=int),  # [N] out: NaN / inf components this step (zeroed before the launch)
):
    n, leg, j = wp.tid()
    raw = actuation.actions[n, leg, j]
    if not wp.isfinite(raw):
        # clamp would turn NaN into -clip: a NaN world would be driven like a -1e9 one. Apply 0 and count it.
        raw = 0.0
        wp.atomic_add(nonfinite_actions, n, 1)
    a = wp.clamp(raw, -act.clip_actions, act.clip_actions)
    actuation.last_action[n, leg, j] = a
    actuation.joint_target[n, leg, j] = robot.default_q[leg, j] + act.action_scale * a + joint_correction[n, leg][j]
    dynamic = float(0.0)
    if act.joint_dynamic_error > 0.0:
        flat = ((act.world_offset + n) * 4 + leg) * 3 + j
        rng = wp.rand_init(act.seed + 104729 * step_counter[0], flat)
        dynamic = wp.randf(rng, -act.joint_dynamic_error, act.joint_dynamic_error)
    actuation.joint_error_scale[n, leg, j] = 1.0 + episode.joint_static_error[n, leg, j] + dynamic


@wp.kernel
def pd_torques(
    robot: Robot,
    act: ActuationParams,
    joint_q: wp.array(dtype=float),
    joint_qd: wp.array(dtype=float),
    episode: EpisodeState,  # stiffness_scale, damping_scale, the failure
    actuation: ActuationState,  # joint_target, joint_error_scale
    # output
    joint_f: wp.array(dtype=float),
):
    n, leg, j = wp.tid()
    dof = n * robot.dofs_per_world + robot.leg_dof[leg, j]
    qd = joint_qd[dof]
    if act.limp != 0 and leg_failed(episode, n, leg, episode.episode_step[n]) > 0.0:
        joint_f[dof] = -act.limp_damping * qd  # a dead motor: the joint is passive
        return
    q = joint_q[n * robot.coords_per_world + robot.leg_coord[leg, j]] * actuation.joint_error_scale[n, leg, j]
    kp = act.stiffness * episode.stiffness_scale[n]
    kd = act.damping * episode.damping_scale[n]
    tau = kp * (actuation.joint_target[n, leg, j] - q) - kd * qd
    joint_f[dof] = wp.clamp(tau, -act.effort_limit, act.effort_limit)


@wp.kernel
def collect_capacity_overflow(
    solver_overflow: wp.array(dtype=wp.int32),  # [N] the solver's overflow bits of the substep just taken
    capacity_bits: int,  # the bits that mean contacts or constraint rows were dropped
    contact_overflow: wp.array(dtype=int),  # [N] or-ed over the step's substeps
):
    n = wp.tid()
    contact_overflow[n] = contact_overflow[n] | (int(solver_overflow[n]) & capacity_bits)


@wp.kernel
def advance_counter(counter: wp.array(dtype=int)):
    counter[0] = counter[0] + 1


@wp.kernel
def gather_leg_rmp_inputs(
    robot: Robot,
    task: TaskParams,
    joint_q: wp.array(dtype=float),
    joint_qd: wp.array(dtype=float),
    body_q: wp.array(dtype=wp.transform),
    measured: Measurements,  # com
    episode: EpisodeState,  # the target and the clock
    # outputs
    leg_q: wp.array2d(dtype=wp.vec3),  # [N, 4]
    leg_qd: wp.array2d(dtype=wp.vec3),
    com_trunk: wp.array(dtype=wp.vec3),  # [N] centre of mass in the trunk frame
    com_target_trunk: wp.array(dtype=wp.vec3),  # [N] its target in the trunk frame
):
    n = wp.tid()
    c = n * robot.coords_per_world
    d = n * robot.dofs_per_world
    for leg in range(4):
        leg_q[n, leg] = wp.vec3(
            joint_q[c + robot.leg_coord[leg, 0]],
            joint_q[c + robot.leg_coord[leg, 1]],
            joint_q[c + robot.leg_coord[leg, 2]],
        )
        leg_qd[n, leg] = wp.vec3(
            joint_qd[d + robot.leg_dof[leg, 0]],
            joint_qd[d + robot.leg_dof[leg, 1]],
            joint_qd[d + robot.leg_dof[leg, 2]],
        )
    X = body_q[n * robot.bodies_per_world + robot.base_body]
    target = com_target_at(
        episode.target_origin[n],
        episode.target_heading[n],
        task.target_speed,
        float(episode.episode_step[n]) * task.control_dt,
    )
    com_trunk[n] = wp.transform_point(wp.transform_inverse(X), measured.com[n])
    com_target_trunk[n] = wp.transform_point(wp.transform_inverse(X), target)
