"""Per-world model parameters (trunk mass and centre-of-mass height, friction), drawn on the host.

Changing model parameters needs the host, so it happens at construction and in `set_world_offset`, never inside a
step; per-episode terms (pose, PD gains, joint errors) are drawn by the reset kernel on the device. Draws are
keyed by (seed, global world index), so a world gets the same parameters in any batch size.
"""

from __future__ import annotations

import newton
import numpy as np

from warp_quad.env.config import RandomizationConfig
from warp_quad.env.robot import RobotLayout

RANDOMIZED_MODEL_ARRAYS = (
    "body_mass",
    "body_inertia",
    "body_inv_mass",
    "body_inv_inertia",
    "body_com",
    "shape_material_mu",
)


class ModelRandomizer:
    """Holds the nominal model parameters and writes randomised ones into the model's arrays (same storage)."""

    def __init__(self, model: newton.Model, layout: RobotLayout):
        self.model = model
        self.layout = layout
        self.nominal = {k: getattr(model, k).numpy().copy() for k in RANDOMIZED_MODEL_ARRAYS}

    def apply(self, r: RandomizationConfig, seed: int, world_offset: int) -> dict:
        """Draw and write every world's parameters; returns the draws per world."""
        m, L = self.model, self.layout
        n = L.num_worlds
        draws = np.stack(
            [np.random.default_rng([seed, 7_777, world_offset + w]).uniform(-1.0, 1.0, 3) for w in range(n)]
        )  # [N, 3]: mass, com height, friction
        on = r.enabled
        mass_scale = 1.0 + (r.mass_error * draws[:, 0] if on and r.mass else 0.0) * np.ones(n)
        com_dz = (r.com_height_error * draws[:, 1] if on and r.com_height else 0.0) * np.ones(n)
        mu_scale = 1.0 + (r.friction_error * draws[:, 2] if on and r.friction else 0.0) * np.ones(n)
        base = np.arange(n) * L.bodies_per_world + L.base_body
        values = {k: v.copy() for k, v in self.nominal.items()}
        values["body_mass"][base] *= mass_scale
        values["body_inertia"][base] *= mass_scale[:, None, None]
        values["body_inv_mass"][base] /= mass_scale
        values["body_inv_inertia"][base] /= mass_scale[:, None, None]
        values["body_com"][base, 2] += com_dz
        world = m.shape_world.numpy()
        robot_shapes = world >= 0
        values["shape_material_mu"][robot_shapes] *= mu_scale[world[robot_shapes]]
        for key, value in values.items():
            getattr(m, key).assign(value)
        return {"trunk_mass_scale": mass_scale, "trunk_com_dz": com_dz, "friction_scale": mu_scale}
