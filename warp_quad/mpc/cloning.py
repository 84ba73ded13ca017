"""Clone evaluated robots into planning worlds: planning world p of a `copies`-fold planning env is a copy of
evaluated world p // copies.

Both envs must be built from the same EnvConfig (bar the number of worlds); `clone_state` only launches a kernel,
so it can sit inside a captured graph. `clone_model` changes model parameters and tells the solver on the host: it
runs when the evaluated env's model parameters change (a new evaluation batch), never inside a rollout.
"""

from __future__ import annotations

import warp as wp

import newton

from warp_quad.kernels.env.cloning import clone_world_model, clone_world_state

MODEL_FLAGS = newton.ModelFlags.BODY_INERTIAL_PROPERTIES | newton.ModelFlags.SHAPE_PROPERTIES


class WorldCloner:
    def __init__(self, source, planning, copies: int):
        if planning.num_envs != source.num_envs * copies:
            raise ValueError(f"planning env has {planning.num_envs} worlds, expected {source.num_envs} x {copies}")
        if source.layout.coords_per_world != planning.layout.coords_per_world:
            raise ValueError("source and planning envs hold different robots")
        self.source, self.planning, self.copies = source, planning, copies

    def clone_state(self) -> None:
        src, dst, L = self.source, self.planning, self.planning.layout
        ws, wd = src.buffers, dst.buffers
        per_world = ("episode_step", "target_origin", "target_heading", "stiffness_scale", "damping_scale",
                     "joint_static_error", "joint_target", "last_action", "choice", "com")
        wp.launch(
            clone_world_state,
            dim=dst.num_envs,
            inputs=[self.copies, L.coords_per_world, L.dofs_per_world, L.bodies_per_world,
                    src.state_0.joint_q, src.state_0.joint_qd, src.state_0.body_q, src.state_0.body_qd,
                    src.solver.mjw_data.qacc_warmstart, *[getattr(ws, k) for k in per_world]],
            outputs=[dst.state_0.joint_q, dst.state_0.joint_qd, dst.state_0.body_q, dst.state_0.body_qd,
                     dst.solver.mjw_data.qacc_warmstart, *[getattr(wd, k) for k in per_world]],
            device=dst.wp_device,
        )

    def clone_model(self) -> None:
        src, dst, L = self.source.model, self.planning.model, self.planning.layout
        names = ("body_mass", "body_inv_mass", "body_inertia", "body_inv_inertia", "body_com", "shape_material_mu")
        wp.launch(
            clone_world_model,
            dim=self.planning.num_envs,
            inputs=[self.copies, L.bodies_per_world, L.shapes_per_world, *[getattr(src, k) for k in names]],
            outputs=[getattr(dst, k) for k in names],
            device=self.planning.wp_device,
        )
        self.planning.solver.notify_model_changed(MODEL_FLAGS)
