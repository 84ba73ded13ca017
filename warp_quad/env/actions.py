"""The action interface between the policy's outputs and the joint targets.

Every method sends per-leg joint offsets (mappo: [N, 4, 3]; ppo: [N, 12], reshaped to [N, 4, 3]). The `ours`
method also sends a discrete RMP choice per leg; its action layer evaluates the chosen RMP for every leg on the
device and writes the joint-target correction `joint_correction` that the joint-target kernel adds to the offsets.
"""

from __future__ import annotations

import warp as wp

from warp_quad.kernels.env.actuation import gather_leg_rmp_inputs
from warp_quad.kernels.env.choice import CHOICE_MODE_CODES, apply_choice_mode
from warp_quad.rmp import LegRMP


class ActionLayer:
    """Owns the joint-target correction `joint_correction` [N, 4] vec3 that the joint-target kernel adds; the base
    layer (offsets) leaves it at zero."""

    uses_choice = False

    def __init__(self, env):
        self.env = env
        self.joint_correction = wp.zeros((env.num_envs, 4), dtype=wp.vec3)

    def apply(self) -> None:
        """Launch the kernels of this layer (called inside the captured control step)."""


class RMPActionLayer(ActionLayer):
    """The `ours` layer: every leg of every world evaluates the RMP its agent chose, on the device.

    Per control step: gather each leg's joint state and the trunk-frame centre of mass and target (one kernel),
    run the composite leg RMP (`warp_quad.rmp.LegRMP`), whose output dq is this layer's `joint_correction`, added
    by the joint-target kernel to `q_default + action_scale * u` (docs/ENVIRONMENT.md, "Action model").
    """

    uses_choice = True

    def __init__(self, env):
        self.env = env
        cfg = env.cfg.action
        n = env.num_envs
        self.leg_q = wp.zeros((n, 4), dtype=wp.vec3)
        self.leg_qd = wp.zeros((n, 4), dtype=wp.vec3)
        self.com_trunk = wp.zeros(n, dtype=wp.vec3)
        self.com_target_trunk = wp.zeros(n, dtype=wp.vec3)
        self.rmp = LegRMP(
            n,
            env.geometry,
            dt=env.control_dt,
            device=env.wp_device,
            blend=cfg.rmp_composition == "blend",
            reg=cfg.resolve_lambda,
            correction_scale=cfg.rmp_scale,
            correction_clip=cfg.rmp_clip,
            keep_qdd=False,
        )
        self.joint_correction = self.rmp.dq
        self.choice_mode = CHOICE_MODE_CODES[cfg.choice]

    def apply(self) -> None:
        env, b, s = self.env, self.env.buffers, self.env.state_0
        wp.launch(
            apply_choice_mode,
            dim=(env.num_envs, 4),
            inputs=[self.choice_mode, env.cfg.seed, env.cfg.world_offset, b.step_counter, b.actuation],
        )
        wp.launch(
            gather_leg_rmp_inputs,
            dim=env.num_envs,
            inputs=[env.robot_args, env.task_args, s.joint_q, s.joint_qd, s.body_q, b.measured, b.episode],
            outputs=[self.leg_q, self.leg_qd, self.com_trunk, self.com_target_trunk],
        )
        self.rmp.launch(self.leg_q, self.leg_qd, self.com_trunk, self.com_target_trunk, b.actuation.choice)


def make_action_layer(env) -> ActionLayer:
    mode = env.cfg.action.mode
    if mode == "offsets":
        return ActionLayer(env)
    if mode == "ours":
        return RMPActionLayer(env)
    raise ValueError(f"unknown action mode {mode!r}")
