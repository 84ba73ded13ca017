"""Per-agent observations and the centralised critic state, laid out as declared in OBS_LAYOUT / STATE_LAYOUT.

Both start with the same trunk features (TRUNK_LAYOUT); the agent (leg) observation adds that leg's own
quantities, the critic state all legs' quantities leg-major (LF, RF, LH, RH). Every offset the kernel writes is
derived from the layouts, and so are OBS_DIM, STATE_DIM and the tables in docs/ENVIRONMENT.md.
"""

import warp as wp

from warp_quad.kernels.env.params import Robot, TaskParams
from warp_quad.kernels.env.rewards import com_target_at
from warp_quad.kernels.env.vector_layout import VectorLayout
from warp_quad.kernels.env.world_state import ActuationState, EpisodeState, Measurements, leg_failed

TRUNK_LAYOUT = VectorLayout(
    (
        ("projected_gravity", 3, "world -z in the trunk frame"),
        ("linear_velocity", 3, "trunk linear velocity, trunk frame [m/s]"),
        ("angular_velocity", 3, "trunk angular velocity, trunk frame [rad/s]"),
        ("com_to_target", 3, "centre-of-mass target minus centre of mass, trunk frame [m]"),
        ("target_velocity", 3, "velocity of the centre-of-mass target, trunk frame [m/s]"),
        ("trunk_height", 1, "height of the trunk origin above the ground [m]"),
        ("posture_axis", 3, "the task's posture axis (as a world direction) in the trunk frame"),
    )
)
OBS_LAYOUT = VectorLayout(
    TRUNK_LAYOUT.fields
    + (
        ("joint_pos", 3, "the leg's joint positions minus the standing pose [rad]"),
        ("joint_vel", 3, "the leg's joint velocities [rad/s]"),
        ("last_action", 3, "the leg's last continuous action (clipped)"),
        ("last_choice", 1, "the leg's last RMP choice (0 target, 1 collision)"),
        ("foot_contact", 1, "1 if the leg's foot touches the ground"),
        ("penalised", 1, "1 if the task penalises this leg touching the ground (from a `lift` failure on too)"),
        ("leg_id", 4, "one-hot leg (LF, RF, LH, RH)"),
        ("phase", 1, "episode phase t / T"),
    )
)
STATE_LAYOUT = VectorLayout(
    TRUNK_LAYOUT.fields
    + (
        ("joint_pos", 12, "joint positions minus the standing pose, leg-major [rad]"),
        ("joint_vel", 12, "joint velocities, leg-major [rad/s]"),
        ("last_action", 12, "last continuous actions, leg-major"),
        ("last_choice", 4, "last RMP choice of each leg"),
        ("foot_contact", 4, "foot contact of each leg"),
        ("penalised", 4, "penalised flag of each leg"),
        ("phase", 1, "episode phase t / T"),
    )
)
FAILED_LEGS_FIELD = ("failed_legs", 4, "1 for each leg (LF, RF, LH, RH) that has failed (task.failure_observed only)")
FAILURE_OBS_LAYOUT = VectorLayout(OBS_LAYOUT.fields + (FAILED_LEGS_FIELD,))
FAILURE_STATE_LAYOUT = VectorLayout(STATE_LAYOUT.fields + (FAILED_LEGS_FIELD,))
OBS_DIM = OBS_LAYOUT.dim
STATE_DIM = STATE_LAYOUT.dim
assert OBS_LAYOUT.starts_with(TRUNK_LAYOUT) and STATE_LAYOUT.starts_with(TRUNK_LAYOUT)


def observation_layouts(failure_observed: bool) -> tuple[VectorLayout, VectorLayout]:
    """(per-agent observation, critic state) layouts of a task: the failed-leg flags come last, so the other
    fields keep their offsets and a policy trained without them still reads its observation."""
    return (FAILURE_OBS_LAYOUT, FAILURE_STATE_LAYOUT) if failure_observed else (OBS_LAYOUT, STATE_LAYOUT)


T_GRAVITY = wp.constant(TRUNK_LAYOUT.offset("projected_gravity"))
T_LIN_VEL = wp.constant(TRUNK_LAYOUT.offset("linear_velocity"))
T_ANG_VEL = wp.constant(TRUNK_LAYOUT.offset("angular_velocity"))
T_COM_TO_TARGET = wp.constant(TRUNK_LAYOUT.offset("com_to_target"))
T_TARGET_VEL = wp.constant(TRUNK_LAYOUT.offset("target_velocity"))
T_HEIGHT = wp.constant(TRUNK_LAYOUT.offset("trunk_height"))
T_POSTURE = wp.constant(TRUNK_LAYOUT.offset("posture_axis"))
O_JOINT_POS = wp.constant(OBS_LAYOUT.offset("joint_pos"))
O_JOINT_VEL = wp.constant(OBS_LAYOUT.offset("joint_vel"))
O_LAST_ACTION = wp.constant(OBS_LAYOUT.offset("last_action"))
O_LAST_CHOICE = wp.constant(OBS_LAYOUT.offset("last_choice"))
O_FOOT_CONTACT = wp.constant(OBS_LAYOUT.offset("foot_contact"))
O_PENALISED = wp.constant(OBS_LAYOUT.offset("penalised"))
O_LEG_ID = wp.constant(OBS_LAYOUT.offset("leg_id"))
O_PHASE = wp.constant(OBS_LAYOUT.offset("phase"))
O_FAILED = wp.constant(FAILURE_OBS_LAYOUT.offset("failed_legs"))
S_JOINT_POS = wp.constant(STATE_LAYOUT.offset("joint_pos"))
S_JOINT_VEL = wp.constant(STATE_LAYOUT.offset("joint_vel"))
S_LAST_ACTION = wp.constant(STATE_LAYOUT.offset("last_action"))
S_LAST_CHOICE = wp.constant(STATE_LAYOUT.offset("last_choice"))
S_FOOT_CONTACT = wp.constant(STATE_LAYOUT.offset("foot_contact"))
S_PENALISED = wp.constant(STATE_LAYOUT.offset("penalised"))
S_PHASE = wp.constant(STATE_LAYOUT.offset("phase"))
S_FAILED = wp.constant(FAILURE_STATE_LAYOUT.offset("failed_legs"))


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
    write_vec3(out, offset + T_GRAVITY, wp.quat_rotate_inv(q, wp.vec3(0.0, 0.0, -1.0)))
    write_vec3(out, offset + T_LIN_VEL, wp.quat_rotate_inv(q, wp.spatial_top(twist)))
    write_vec3(out, offset + T_ANG_VEL, wp.quat_rotate_inv(q, wp.spatial_bottom(twist)))
    write_vec3(out, offset + T_COM_TO_TARGET, wp.quat_rotate_inv(q, target - com))
    write_vec3(out, offset + T_TARGET_VEL, wp.quat_rotate_inv(q, target_velocity))
    out[offset + T_HEIGHT] = wp.transform_get_translation(X)[2]
    write_vec3(out, offset + T_POSTURE, wp.quat_rotate_inv(q, posture_axis))


@wp.kernel
def compute_observations(
    robot: Robot,
    task: TaskParams,
    joint_q: wp.array(dtype=float),
    joint_qd: wp.array(dtype=float),
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    measured: Measurements,  # com, foot_contact, diverged
    episode: EpisodeState,  # the target and the clock
    actuation: ActuationState,  # last_action, choice
    mask: wp.array(dtype=bool),
    only_masked: int,
    # outputs (flat views of [N, 4, task.obs_dim] and [N, task.state_dim])
    obs: wp.array(dtype=float),
    state: wp.array(dtype=float),
):
    n = wp.tid()
    if only_masked != 0 and not mask[n]:
        return
    obs_dim, state_dim = task.obs_dim, task.state_dim
    s0 = n * state_dim
    if measured.diverged[n]:
        # never hand non-finite numbers to the learner; the world is being reset
        for k in range(state_dim):
            state[s0 + k] = 0.0
        for k in range(4 * obs_dim):
            obs[n * 4 * obs_dim + k] = 0.0
        return

    base = n * robot.bodies_per_world + robot.base_body
    X = body_q[base]
    twist = body_qd[base]
    seconds = float(episode.episode_step[n]) * task.control_dt
    target = com_target_at(episode.target_origin[n], episode.target_heading[n], task.target_speed, seconds)
    target_velocity = episode.target_heading[n] * task.target_speed
    phase = float(episode.episode_step[n]) / float(task.max_episode_steps)
    com = measured.com[n]

    step = episode.episode_step[n]  # the failure as the next step's physics will have it
    failed = wp.vec4(0.0)
    for leg in range(4):
        failed[leg] = leg_failed(episode, n, leg, step)
    penalised = task.penalised
    if task.failure_lift != 0:
        penalised = wp.max(task.penalised, failed)

    write_trunk_features(state, s0, X, twist, com, target, target_velocity, task.posture_axis)
    for leg in range(4):
        o0 = (n * 4 + leg) * obs_dim
        write_trunk_features(obs, o0, X, twist, com, target, target_velocity, task.posture_axis)
        for j in range(3):
            q = joint_q[n * robot.coords_per_world + robot.leg_coord[leg, j]] - robot.default_q[leg, j]
            qd = joint_qd[n * robot.dofs_per_world + robot.leg_dof[leg, j]]
            a = actuation.last_action[n, leg, j]
            obs[o0 + O_JOINT_POS + j] = q
            obs[o0 + O_JOINT_VEL + j] = qd
            obs[o0 + O_LAST_ACTION + j] = a
            state[s0 + S_JOINT_POS + leg * 3 + j] = q
            state[s0 + S_JOINT_VEL + leg * 3 + j] = qd
            state[s0 + S_LAST_ACTION + leg * 3 + j] = a
        choice = float(actuation.choice[n, leg])
        obs[o0 + O_LAST_CHOICE] = choice
        obs[o0 + O_FOOT_CONTACT] = measured.foot_contact[n, leg]
        obs[o0 + O_PENALISED] = penalised[leg]
        for k in range(4):
            obs[o0 + O_LEG_ID + k] = wp.where(k == leg, 1.0, 0.0)
        obs[o0 + O_PHASE] = phase
        if obs_dim > O_FAILED:  # the layout ends with the failed-leg flags (observation_layouts)
            for k in range(4):
                obs[o0 + O_FAILED + k] = failed[k]
            state[s0 + S_FAILED + leg] = failed[leg]
        state[s0 + S_LAST_CHOICE + leg] = choice
        state[s0 + S_FOOT_CONTACT + leg] = measured.foot_contact[n, leg]
        state[s0 + S_PENALISED + leg] = penalised[leg]
    state[s0 + S_PHASE] = phase
