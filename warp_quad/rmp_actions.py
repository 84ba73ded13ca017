"""The `ours` action layer: every leg of every world evaluates the RMP its agent chose, on the device.

Per control step: gather each leg's joint state and the trunk-frame centre of mass and target (one kernel), run
the composite leg RMP (`warp_quad.rmp.LegRMP`), and leave the joint-target correction dq in env.wp["rmp_dq"],
which the joint-target kernel adds to `q_default + action_scale * u` (DESIGN.md, "The action model").
"""

from __future__ import annotations

import warp as wp

from .actions import ActionLayer
from .kernels.actuation import gather_leg_rmp_inputs
from .rmp import LegRMP


class RMPActionLayer(ActionLayer):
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

    def apply(self) -> None:
        env, w, L = self.env, self.env.wp, self.env.layout
        wp.launch(
            gather_leg_rmp_inputs,
            dim=env.num_envs,
            inputs=[env.state_0.joint_q, env.state_0.joint_qd, env._leg_coord, env._leg_dof, L.coords_per_world,
                    L.dofs_per_world, env.state_0.body_q, L.bodies_per_world, L.base_body, w["com"], w["target_origin"],
                    w["target_heading"], env.task.target_speed, env.control_dt, w["episode_step"]],
            outputs=[self.leg_q, self.leg_qd, self.com_trunk, self.com_target_trunk],
        )
        self.rmp.launch(self.leg_q, self.leg_qd, self.com_trunk, self.com_target_trunk, w["choice"])
