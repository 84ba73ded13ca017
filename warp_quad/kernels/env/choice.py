"""The RMP each leg runs this control step: the policy's choice, or an override for the choice ablation."""

import warp as wp

from warp_quad.kernels.conventions import RMP_CHOICES
from warp_quad.kernels.env.world_state import ActuationState

# env.action.choice -> the code the kernel reads: the policy's choice, one RMP for every leg, or a coin
CHOICE_MODES = ("learned", *RMP_CHOICES, "random")
CHOICE_MODE_CODES = {mode: code for code, mode in enumerate(CHOICE_MODES)}
MODE_LEARNED = wp.constant(CHOICE_MODE_CODES["learned"])
MODE_RANDOM = wp.constant(CHOICE_MODE_CODES["random"])
RANDOM_CHOICE_STREAM = 1 << 30  # keeps the choice draws apart from the joint-error draws of the same step


@wp.kernel
def apply_choice_mode(
    mode: int,  # CHOICE_MODE_CODES
    seed: int,
    world_offset: int,
    step_counter: wp.array(dtype=int),  # [1] control steps taken
    # choice: the policy's in, the applied one out (what the agents observe); applied_choice out, kept through resets
    actuation: ActuationState,
):
    n, leg = wp.tid()
    k = actuation.choice[n, leg]
    if mode != MODE_LEARNED and mode != MODE_RANDOM:
        k = mode - 1  # one RMP for every leg: CHOICE_MODES[1 + k] is RMP_CHOICES[k]
    elif mode == MODE_RANDOM:
        # keyed by (seed, global world, leg, step): the same draws in any batch size, no host involved
        rng = wp.rand_init(seed + 104729 * step_counter[0], RANDOM_CHOICE_STREAM + (world_offset + n) * 4 + leg)
        k = int(wp.randf(rng) < 0.5)
    actuation.choice[n, leg] = k
    actuation.applied_choice[n, leg] = k
