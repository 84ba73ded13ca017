"""One world's view: the robot at a given qpos, seen by a camera that follows the trunk, with markers.

Markers (drawn into the scene, not part of the model): the centre-of-mass target as a yellow sphere and a sphere
around each foot, red while it touches the ground and green
while it does not (the colours of the USD capture). Legs the task penalises for touching the ground are tinted, and
a leg that has failed (the failure tasks) is tinted from the frame it fails in.
"""

from __future__ import annotations

import mujoco
import numpy as np

from warp_quad.kernels.conventions import LEGS
from warp_quad.render.scene import RenderScene

CONTACT_RGBA = (0.95, 0.1, 0.1, 0.75)
NO_CONTACT_RGBA = (0.1, 0.85, 0.2, 0.75)
COM_TARGET_RGBA = (1.0, 0.85, 0.0, 0.9)
PENALISED_LEG_RGBA = (0.55, 0.25, 0.85, 1.0)  # purple: not a contact colour
FAILED_LEG_RGBA = (0.1, 0.75, 1.0, 1.0)  # cyan: not a contact, penalised or trunk colour
FOOT_MARKER_SCALE = 1.4  # marker radius relative to the foot sphere, so it shows around the foot
COM_TARGET_RADIUS = 0.06


class TrackingCamera:
    """A free camera looking at the trunk from a fixed bearing; the look-at point follows the trunk smoothly."""

    def __init__(
        self, distance: float = 2.6, azimuth: float = 135.0, elevation: float = -18.0, smoothing: float = 0.15
    ):
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance, self.camera.azimuth, self.camera.elevation = distance, azimuth, elevation
        self.smoothing = smoothing  # fraction of the way to the trunk per frame: no jitter from the gait
        self._lookat: np.ndarray | None = None

    def follow(self, trunk_position: np.ndarray, jump: bool = False) -> mujoco.MjvCamera:
        target = np.array([trunk_position[0], trunk_position[1], max(0.3, float(trunk_position[2]))])
        if self._lookat is None or jump:
            self._lookat = target
        else:
            self._lookat = self._lookat + self.smoothing * (target - self._lookat)
        self.camera.lookat[:] = self._lookat
        return self.camera


class GaitRenderer:
    """Renders frames of one robot at a time (call ``frame`` per world per time step)."""

    def __init__(self, scene: RenderScene, width: int, height: int, penalised_legs=()):
        self.scene = scene
        self.model = scene.model
        for leg in penalised_legs:
            self.model.geom_rgba[scene.leg_geoms[leg]] = PENALISED_LEG_RGBA
        self.leg_rgba = {leg: self.model.geom_rgba[scene.leg_geoms[leg]].copy() for leg in LEGS}
        self.leg_material = {leg: self.model.geom_matid[scene.leg_geoms[leg]].copy() for leg in LEGS}
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height=int(height), width=int(width))
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = True
        self.foot_radius = self.model.geom_size[scene.foot_geoms, 0].copy()

    def frame(
        self,
        qpos: np.ndarray,
        camera: TrackingCamera,
        com_target=None,
        foot_contact=None,
        failed_legs=None,
        jump: bool = False,
    ) -> np.ndarray:
        """RGB uint8 [height, width, 3] of the robot at ``qpos`` (MuJoCo layout), with its markers; ``failed_legs``
        [4] tints the legs that have failed."""
        for i, leg in enumerate(LEGS):
            geoms, failed = self.scene.leg_geoms[leg], failed_legs is not None and bool(failed_legs[i])
            self.model.geom_rgba[geoms] = FAILED_LEG_RGBA if failed else self.leg_rgba[leg]
            self.model.geom_matid[geoms] = -1 if failed else self.leg_material[leg]  # a material would hide the rgba
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        cam = camera.follow(self.data.xpos[self.scene.base_body], jump=jump)
        self.renderer.update_scene(self.data, camera=cam)
        if com_target is not None:
            self._sphere(com_target, COM_TARGET_RADIUS, COM_TARGET_RGBA)
        if foot_contact is not None:
            for i in range(len(LEGS)):
                rgba = CONTACT_RGBA if foot_contact[i] else NO_CONTACT_RGBA
                self._sphere(
                    self.data.geom_xpos[self.scene.foot_geoms[i]], FOOT_MARKER_SCALE * self.foot_radius[i], rgba
                )
        return self.renderer.render()

    def _sphere(self, position, radius: float, rgba) -> None:
        scene = self.renderer.scene
        if scene.ngeom >= scene.maxgeom:
            return
        mujoco.mjv_initGeom(
            scene.geoms[scene.ngeom],
            mujoco.mjtGeom.mjGEOM_SPHERE,
            np.array([radius, 0.0, 0.0]),
            np.asarray(position, dtype=np.float64),
            np.eye(3).ravel(),
            np.asarray(rgba, dtype=np.float32),
        )
        scene.ngeom += 1

    def close(self) -> None:
        self.renderer.close()  # free the GL context now, not in a finaliser at interpreter exit
