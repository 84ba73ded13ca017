"""A trunk-height term the MPC's objective may add to the paper's reward: the trunk should not sink.

Sampling MPC on the paper's reward leans towards a moving target and lets the trunk sink by a centimetre or so per
replan horizon, which exp(-|dz|) barely charges, until the robot sits down (docs/MPC.md). MuJoCo MPC's quadruped
task keeps a height residual for this reason. The cost is weight * (dz / tolerance)^2 per step, dz the centre of
mass's height minus its target's, subtracted from the return.
"""

import warp as wp


@wp.kernel
def subtract_height_cost(
    weight: float,
    tolerance: float,  # [m] a height error of this much costs `weight` per step
    com_error: wp.array(dtype=wp.vec3),  # [P] centre of mass minus its target at the end of the step
    done: wp.array(dtype=bool),  # [P] the episode ended this step (the world was reset: nothing to score)
    alive: wp.array(dtype=int),  # [P] 1 until the world's episode ends (accumulate_return clears it)
    total: wp.array(dtype=float),  # [P] in/out: return over the horizon
):
    p = wp.tid()
    if alive[p] == 0 or done[p]:
        return
    miss = com_error[p][2] / tolerance
    total[p] = total[p] - weight * miss * miss
