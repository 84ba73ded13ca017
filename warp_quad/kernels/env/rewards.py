"""The paper's reward as a table of named terms, and the episode's end, per world, in one fused kernel.

R = gamma_r^t * sum_legs r_gap + r_angle - w_c * sum_{penalised legs} C_leg (Wang et al. 2024), with
r_gap = exp(-(|dx| + |dy| + |dz|)) of the centre of mass minus its target and r_angle = exp(-psi) of the angle
between the trunk's posture axis and world z. Beyond the paper, a fall term (weight 0 by default) charges the step
on which an episode ends in a fall.

Every term is a `wp.func` from one world's `RewardInputs` to a value per leg (agent); agent i receives
sum_k weight_k * value_k[i], and the term buffer [N, K] holds each weighted term summed over the legs, in
REWARD_TERMS order, so the four agents' rewards add up to the sum of the terms. The weights come from
`task.reward_weights` (defaults below). Adding a term: write its func, add its row.
"""

from typing import NamedTuple

import warp as wp

from warp_quad.kernels.env.params import Robot, TaskParams
from warp_quad.kernels.env.world_state import EpisodeState, Measurements, StepOutputs, leg_failed


@wp.func
def com_target_at(origin: wp.vec3, heading: wp.vec3, speed: float, seconds: float) -> wp.vec3:
    return origin + heading * (speed * seconds)


@wp.func
def posture_angle(base_rot: wp.quat, posture_axis: wp.vec3) -> float:
    axis = wp.quat_rotate(base_rot, posture_axis)
    return wp.acos(wp.clamp(axis[2], -1.0, 1.0))


@wp.struct
class RewardInputs:
    """What the reward terms see of one world at the end of a control step."""

    com_error: wp.vec3  # centre of mass minus its target, world frame [m]
    posture_angle: float  # psi [rad]
    gap_decay_weight: float  # gamma_r^t
    leg_contact: wp.vec4  # 1 where any part of the leg touches the ground
    penalised: wp.vec4  # 1 for legs the task penalises
    fell: float  # 1 when this step ends the episode as a fall (not the time limit)


@wp.func
def gap_reward(s: RewardInputs) -> wp.vec4:
    err = s.com_error
    gap = wp.exp(-(wp.abs(err[0]) + wp.abs(err[1]) + wp.abs(err[2])))
    return wp.vec4(s.gap_decay_weight * gap)


@wp.func
def angle_reward(s: RewardInputs) -> wp.vec4:
    return wp.vec4(wp.exp(-s.posture_angle))


@wp.func
def penalised_contact(s: RewardInputs) -> wp.vec4:
    return wp.cw_mul(s.leg_contact, s.penalised)


@wp.func
def fall(s: RewardInputs) -> wp.vec4:
    return wp.vec4(0.25 * s.fell)


class RewardTerm(NamedTuple):
    name: str
    func: wp.Function  # RewardInputs -> wp.vec4, one value per leg
    weight: float  # default of task.reward_weights[name]
    meaning: str


REWARD_TERMS = (
    RewardTerm("gap", gap_reward, 1.0, "gamma_r^t r_gap, received by every agent (the paper's sum over legs)"),
    RewardTerm("angle", angle_reward, 0.25, "r_angle, a team term: each of the four agents receives a quarter"),
    RewardTerm("contact_penalty", penalised_contact, -1.0, "C_leg of the agent's own leg if penalised; weight -w_c"),
    RewardTerm("fall", fall, 0.0, "1 on the step that ends an episode in a fall, a quarter to each agent; weight -w_f"),
)
REWARD_TERM_NAMES = tuple(term.name for term in REWARD_TERMS)
_TERM_FUNCS = tuple(term.func for term in REWARD_TERMS)


@wp.kernel
def rewards_and_terminations(
    robot: Robot,
    task: TaskParams,
    body_q: wp.array(dtype=wp.transform),
    measured: Measurements,
    episode: EpisodeState,  # the target; episode_step in/out (advanced by one)
    out: StepOutputs,  # every field
):
    n = wp.tid()
    t = episode.episode_step[n] + 1
    episode.episode_step[n] = t
    failed = wp.vec4(0.0)
    for leg in range(4):
        out.foot_contact_out[n, leg] = measured.foot_contact[n, leg]
        out.leg_contact_out[n, leg] = measured.leg_contact[n, leg]
        out.thigh_contact_out[n, leg] = measured.thigh_contact[n, leg]
        failed[leg] = leg_failed(episode, n, leg, t - 1)  # the failure as the step's physics had it
        out.failed_legs_out[n, leg] = failed[leg]

    if measured.diverged[n]:
        # A diverging world ends here with no reward; nothing of it reaches the learner.
        for leg in range(4):
            out.reward[n, leg] = 0.0
        for k in range(wp.static(len(REWARD_TERMS))):
            out.reward_terms[n, k] = 0.0
        out.com_error[n] = wp.vec3(0.0)
        out.com_target[n] = wp.vec3(0.0)
        out.terminated[n] = True
        out.truncated[n] = False
        out.done[n] = True
        out.episode_length[n] = t
        wp.atomic_add(out.diverged_resets, 0, 1)
        return

    X = body_q[n * robot.bodies_per_world + robot.base_body]
    base_pos = wp.transform_get_translation(X)
    target = com_target_at(
        episode.target_origin[n], episode.target_heading[n], task.target_speed, float(t) * task.control_dt
    )
    err = measured.com[n] - target
    out.com_error[n] = err
    out.com_target[n] = target
    psi = posture_angle(wp.transform_get_rotation(X), task.posture_axis)

    inputs = RewardInputs()
    inputs.com_error = err
    inputs.posture_angle = psi
    inputs.gap_decay_weight = wp.pow(task.gap_decay, float(t))
    contact = measured.leg_contact
    inputs.leg_contact = wp.vec4(contact[n, 0], contact[n, 1], contact[n, 2], contact[n, 3])
    inputs.penalised = task.penalised
    if task.failure_lift != 0:
        inputs.penalised = wp.max(task.penalised, failed)  # a lifted failed leg is penalised like walk3's LF
    fell = measured.trunk_lowest[n] < task.contact_height or base_pos[2] < task.min_base_height
    if task.max_tilt > 0.0 and psi > task.max_tilt:
        fell = True
    if task.end_on_penalised_contact != 0 and t > task.contact_grace_steps:
        if wp.dot(inputs.leg_contact, inputs.penalised) > 0.0:
            fell = True
    if task.end_on_thigh_contact != 0:
        for leg in range(4):
            if measured.thigh_contact[n, leg] > 0.0:
                fell = True
    inputs.fell = wp.where(fell, 1.0, 0.0)
    agent_reward = wp.vec4(0.0)
    for k in range(wp.static(len(REWARD_TERMS))):
        weighted = task.reward_weights[k] * wp.static(_TERM_FUNCS[k])(inputs)
        agent_reward += weighted
        out.reward_terms[n, k] = weighted[0] + weighted[1] + weighted[2] + weighted[3]
    for leg in range(4):
        out.reward[n, leg] = agent_reward[leg]

    timed_out = t >= task.max_episode_steps
    out.terminated[n] = fell
    out.truncated[n] = timed_out and not fell
    out.done[n] = fell or timed_out
    out.episode_length[n] = t
