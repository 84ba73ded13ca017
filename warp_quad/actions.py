"""The action interface between the policy's outputs and the joint targets.

Every method sends per-leg joint offsets (mappo: [N, 4, 3]; ppo: [N, 12], reshaped to [N, 4, 3]). The `ours`
method also sends a discrete RMP choice per leg; its action layer evaluates the chosen RMP for every leg on the
device and writes the joint-target correction `rmp_dq` that the joint-target kernel adds to the offsets.
"""

from __future__ import annotations


class ActionLayer:
    """Writes env.wp["rmp_dq"] before the joint-target kernel runs; the base layer leaves it at zero."""

    uses_choice = False

    def __init__(self, env):
        self.env = env

    def apply(self) -> None:
        """Launch the kernels of this layer (called inside the captured control step)."""


def make_action_layer(env) -> ActionLayer:
    mode = env.cfg.action.mode
    if mode == "offsets":
        return ActionLayer(env)
    if mode == "ours":
        from .rmp_actions import RMPActionLayer

        return RMPActionLayer(env)
    raise ValueError(f"unknown action mode {mode!r}")
