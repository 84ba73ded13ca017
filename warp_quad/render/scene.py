"""The model MuJoCo renders: our MJCF asset plus a floor, a sky and lights, and the index maps a frame needs.

Rendering reads only the kinematic state (qpos): the env's joint coordinates are mapped onto MuJoCo's qpos by
joint name, so the same asset file draws a Newton rollout and a MuJoCo (sim-to-sim) one alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from warp_quad.env.robot import JOINT_NAMES, LEGS

FLOOR_COLORS = ((0.52, 0.56, 0.60), (0.40, 0.44, 0.48))  # checker squares
SKY_COLORS = ((0.55, 0.68, 0.82), (0.92, 0.94, 0.97))
FLOOR_SQUARE = 0.5  # m per checker square, so speed is visible against the floor


@dataclass(frozen=True)
class RenderScene:
    """A compiled render model and where its robot's parts are."""

    model: mujoco.MjModel
    root_qpos: int  # address of the free joint's 7 coordinates (position, quaternion w x y z)
    joint_qpos: np.ndarray  # [12] qpos address of each joint in JOINT_NAMES order (LEGS x HAA, HFE, KFE)
    base_body: int
    foot_geoms: np.ndarray  # [4] geom id of each foot sphere, LEGS order
    leg_geoms: dict[str, np.ndarray]  # leg -> geom ids of its hip, thigh, shank and foot


def build_scene(asset: str | Path, width: int, height: int) -> RenderScene:
    spec = mujoco.MjSpec.from_file(str(asset))
    spec.visual.global_.offwidth = max(int(width), 640)
    spec.visual.global_.offheight = max(int(height), 480)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.55, 0.55, 0.55]
    spec.visual.quality.shadowsize = 2048

    sky = spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        width=256,
        height=256,
    )
    sky.rgb1, sky.rgb2 = SKY_COLORS[0], SKY_COLORS[1]
    floor_texture = spec.add_texture(
        name="floor",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        width=256,
        height=256,
    )
    floor_texture.rgb1, floor_texture.rgb2 = FLOOR_COLORS[0], FLOOR_COLORS[1]
    floor_material = spec.add_material(name="floor", reflectance=0.0, texuniform=True)
    floor_material.texrepeat = [1.0 / (2.0 * FLOOR_SQUARE), 1.0 / (2.0 * FLOOR_SQUARE)]
    floor_material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor"
    spec.worldbody.add_geom(
        name="render_floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 0.05],
        material="floor",
        contype=0,
        conaffinity=0,
    )
    spec.worldbody.add_light(
        name="sun",
        pos=[0.0, 0.0, 6.0],
        dir=[0.3, 0.2, -1.0],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        castshadow=True,
        diffuse=[0.6, 0.6, 0.6],
    )
    model = spec.compile()
    return scene_of(model)


def scene_of(model: mujoco.MjModel) -> RenderScene:
    """Index maps of a compiled model holding our robot (names as in the asset)."""

    def joint(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if len(free) != 1:
        raise ValueError(f"the render model needs one free joint for the trunk, found {len(free)}")
    joint_qpos = np.array([model.jnt_qposadr[joint(name)] for name in JOINT_NAMES], dtype=np.int64)
    leg_geoms = {}
    for leg in LEGS:
        bodies = {
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_{part}") for part in ("HIP", "THIGH", "SHANK")
        }
        leg_geoms[leg] = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies], dtype=np.int64)
    foot_geoms = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_FOOT") for leg in LEGS])
    return RenderScene(
        model=model,
        root_qpos=int(model.jnt_qposadr[free[0]]),
        joint_qpos=joint_qpos,
        base_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base"),
        foot_geoms=foot_geoms,
        leg_geoms=leg_geoms,
    )
