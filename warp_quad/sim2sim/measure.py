"""Host-side measurements of MuJoCo states, as the env's measurement kernel defines them: ground contact is a
shape's lowest point below contact_height over the flat ground z = 0 (no contact sensor)."""

from __future__ import annotations

import mujoco
import numpy as np


def lowest_z(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray) -> np.ndarray:
    """Height of the lowest point of each sphere, capsule or box geom [len(geoms)]."""
    z = data.geom_xpos[geoms, 2].copy()
    rot = data.geom_xmat[geoms].reshape(-1, 3, 3)  # columns: the geom's axes in the world
    size = model.geom_size[geoms]
    kind = model.geom_type[geoms]
    sphere = kind == mujoco.mjtGeom.mjGEOM_SPHERE
    capsule = kind == mujoco.mjtGeom.mjGEOM_CAPSULE
    box = kind == mujoco.mjtGeom.mjGEOM_BOX
    z[sphere] -= size[sphere, 0]
    z[capsule] -= np.abs(rot[capsule, 2, 2]) * size[capsule, 1] + size[capsule, 0]
    z[box] -= (np.abs(rot[box, 2, :]) * size[box]).sum(axis=-1)
    return z


def robot_com(data: mujoco.MjData, base_body: int) -> np.ndarray:
    """Centre of mass of the robot (the subtree of its trunk), world frame."""
    return data.subtree_com[base_body].copy()


def com_velocity_world(model: mujoco.MjModel, data: mujoco.MjData, body: int) -> tuple[np.ndarray, np.ndarray]:
    """(linear velocity of the body's centre of mass, angular velocity), both world frame: Newton's body_qd."""
    velocity = np.zeros(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
    return velocity[3:], velocity[:3]
