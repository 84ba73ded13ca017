"""The action interface between the policy's outputs and the joint targets.

Every method sends per-leg joint offsets (mappo: [N, 4, 3]; ppo: [N, 12], reshaped to [N, 4, 3]). The `ours`
method also sends a discrete RMP choice per leg; its action layer evaluates the chosen RMP for every leg on the
device and writes the joint-target correction `rmp_dq` that the joint-target kernel adds to the offsets.
"""

from __future__ import annotations

import warp as wp

from warp_quad.kernels.env.actuation import gather_leg_rmp_inputs
from warp_quad.kernels.env.choice import CHOICE_MODE_CODES, apply_choice_mode
from warp_quad.rmp import LegRMP


class ActionLayer:
    """Writes env.wp["rmp_dq"] before the joint-target kernel runs; the base layer leaves it at zero."""

    uses_choice = False

    def __init__(self, env):
        self.env = env

    def apply(self) -> None:
        """Launch the kernels of this layer (called inside the captured control step)."""


class RMPActionLayer(ActionLayer):
    """The `ours` layer: every leg of every world evaluates the RMP its agent chose, on the device.

    Per control step: gather each leg's joint state and the trunk-frame centre of mass and target (one kernel),
    run the composite leg RMP (`warp_quad.rmp.LegRMP`), and leave the joint-target correction dq in `rmp_dq`, which
    the joint-target kernel adds to `q_default + action_scale * u` (docs/ENVIRONMENT.md, "Action model").
    """
    uses_choice = True

    def __init__(self, env):
        super().__init__(env)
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
        env.wp["rmp_dq"] = self.rmp.dq
        self.choice_mode = CHOICE_MODE_CODES[cfg.choice]

    def apply(self) -> None:
        env, w, L = self.env, self.env.wp, self.env.layout
        wp.launch(apply_choice_mode, dim=(env.num_envs, 4),
                  inputs=[self.choice_mode, env.cfg.seed, env.cfg.world_offset, w["step_counter"]],
                  outputs=[w["choice"], w["applied_choice"]])
        wp.launch(
            gather_leg_rmp_inputs,
            dim=env.num_envs,
            inputs=[env.state_0.joint_q, env.state_0.joint_qd, env._leg_coord, env._leg_dof, L.coords_per_world,
                    L.dofs_per_world, env.state_0.body_q, L.bodies_per_world, L.base_body, w["com"], w["target_origin"],
                    w["target_heading"], env.task.target_speed, env.control_dt, w["episode_step"]],
            outputs=[self.leg_q, self.leg_qd, self.com_trunk, self.com_target_trunk],
        )
        self.rmp.launch(self.leg_q, self.leg_qd, self.com_trunk, self.com_target_trunk, w["choice"])


def make_action_layer(env) -> ActionLayer:
    mode = env.cfg.action.mode
    if mode == "offsets":
        return ActionLayer(env)
    if mode == "ours":
        from warp_quad.env.actions import RMPActionLayer

        return RMPActionLayer(env)
    raise ValueError(f"unknown action mode {mode!r}")
