"""A reference gait the MPC's objective may add to the paper's reward: swing feet follow a periodic height profile.

Sampling MPC over joint targets finds no stepping pattern on its own within a short horizon: the cheapest way to
follow a slowly moving target is to lean, not to step. DIAL-MPC (Xue et al., ICRA 2025) makes its quadrupeds walk
with a foot-height tracking term on a fixed gait; this is the same idea on our robot. Each supporting leg has a
phase offset; at time t its phase is frac(t / period + offset); in the first `duty` share of a cycle the foot's
lowest point should be on the ground, in the rest it follows height * sin(pi * s), s the share of the swing done.
The cost is weight * sum over gait legs of ((target - foot height) / tolerance)^2, subtracted from the return.
"""

import warp as wp

from warp_quad.kernels.env.measurements import world_shape_lowest_z
from warp_quad.kernels.env.params import Robot
from warp_quad.kernels.env.world_state import EpisodeState


@wp.struct
class GaitReference:
    leg_phase: wp.vec4  # phase offset of each leg in [0, 1), LEGS order
    leg_active: wp.vec4  # 1 for the legs the reference drives (the task's supporting legs)
    period: float  # [s]
    duty: float  # stance share of a cycle
    height: float  # [m] peak foot height in swing
    tolerance: float  # [m] a miss of this much costs `weight` per leg and step
    weight: float
    control_dt: float  # [s]


@wp.func
def gait_foot_height(gait: GaitReference, leg: int, seconds: float) -> float:
    """The reference height of a leg's foot (lowest point above the ground) `seconds` into the episode."""
    phase = seconds / gait.period + gait.leg_phase[leg]
    phase = phase - wp.floor(phase)
    if phase < gait.duty:
        return 0.0
    swing = (phase - gait.duty) / (1.0 - gait.duty)
    return gait.height * wp.sin(wp.pi * swing)


@wp.kernel
def subtract_gait_cost(
    robot: Robot,
    gait: GaitReference,
    body_q: wp.array(dtype=wp.transform),
    episode: EpisodeState,
    done: wp.array(dtype=bool),  # [P] the episode ended this step (the world was reset: nothing to score)
    alive: wp.array(dtype=int),  # [P] 1 until the world's episode ends (accumulate_return clears it)
    total: wp.array(dtype=float),  # [P] in/out: return over the horizon
):
    p = wp.tid()
    if alive[p] == 0 or done[p]:
        return
    seconds = float(episode.episode_step[p]) * gait.control_dt
    cost = float(0.0)
    for leg in range(4):
        if gait.leg_active[leg] > 0.0:
            foot = world_shape_lowest_z(robot, p, robot.leg_shapes[leg, 2], body_q)
            miss = (gait_foot_height(gait, leg, seconds) - wp.max(foot, 0.0)) / gait.tolerance
            cost += miss * miss
    total[p] = total[p] - gait.weight * cost
