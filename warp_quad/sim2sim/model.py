"""The MuJoCo model of the sim-to-sim check: our asset plus a ground plane, with the env's solver settings, and
the robot's kinematics read back from it (the same RobotGeometry the Newton env reads from its model)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from warp_quad.env.config import SimConfig
from warp_quad.env.model import GROUND_FRICTION  # MuJoCo takes the larger of a pair: the robot's 1.0 acts
from warp_quad.env.robot import JOINT_NAMES, TRUNK_CAPSULES, TRUNK_SHAPES, RobotGeometry
from warp_quad.kernels.conventions import LEGS


@dataclass(frozen=True)
class RobotIndex:
    """Where the robot's parts are in the MuJoCo model (JOINT_NAMES / LEGS order throughout)."""

    root_qpos: int
    root_dof: int
    joint_qpos: np.ndarray  # [4, 3]
    joint_dof: np.ndarray  # [4, 3]
    base_body: int
    leg_geoms: np.ndarray  # [4, 3] thigh capsule, shank capsule, foot sphere
    trunk_geoms: np.ndarray  # the trunk's box and capsules


def build_model(asset: str | Path, sim: SimConfig) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(asset))
    spec.worldbody.add_geom(
        name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0], friction=[GROUND_FRICTION, 0.005, 0.0001]
    )
    spec.option.timestep = sim.dt
    # Newton's SolverMuJoCo integrates with implicitfast (the MJCF default would be Euler): the same here, so that
    # what differs is the engine (MuJoCo C in float64 vs MuJoCo Warp in float32), not a chosen option
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if sim.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.impratio = sim.impratio
    # Solver iterations stay MuJoCo's defaults (100 / 50): with the env's 10 / 10, MuJoCo C's Newton solver does not
    # converge on elliptic cones at impratio 100 and the standing robot blows up within half a second (docs/PLAY.md)
    if not sim.self_collisions:
        robot = [g for g in spec.geoms if g.name != "ground"]
        for geom in robot:  # robot geoms touch the ground only
            geom.contype, geom.conaffinity = 2, 1
    return spec.compile()


def robot_index(model: mujoco.MjModel) -> RobotIndex:
    def ident(kind, name):
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise ValueError(f"the MuJoCo model has no {kind.name[6:].lower()} named {name!r}")
        return i

    joints = np.array([ident(mujoco.mjtObj.mjOBJ_JOINT, name) for name in JOINT_NAMES]).reshape(4, 3)
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    geom = lambda name: ident(mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
    return RobotIndex(
        root_qpos=int(model.jnt_qposadr[free[0]]),
        root_dof=int(model.jnt_dofadr[free[0]]),
        joint_qpos=model.jnt_qposadr[joints].astype(np.int64),
        joint_dof=model.jnt_dofadr[joints].astype(np.int64),
        base_body=ident(mujoco.mjtObj.mjOBJ_BODY, "base"),
        leg_geoms=np.array(
            [[geom(f"{leg}_{part}") for part in ("THIGH_capsule", "SHANK_capsule", "FOOT")] for leg in LEGS]
        ),
        trunk_geoms=np.array([geom(name) for name in TRUNK_SHAPES]),
    )


def _capsule_ends(model, g) -> tuple[np.ndarray, np.ndarray, float]:
    axis = np.zeros(3)
    mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, 1.0]), model.geom_quat[g])
    pos, half = model.geom_pos[g], model.geom_size[g, 1]
    return pos - half * axis, pos + half * axis, float(model.geom_size[g, 0])


def leg_geometry(model: mujoco.MjModel) -> RobotGeometry:
    """Leg kinematics and capsules from the MuJoCo model, in the frames RobotGeometry documents."""
    body = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
    geom = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
    thigh = [_capsule_ends(model, geom(f"{leg}_THIGH_capsule")) for leg in LEGS]
    shank = [_capsule_ends(model, geom(f"{leg}_SHANK_capsule")) for leg in LEGS]
    trunk = [_capsule_ends(model, geom(name)) for name in TRUNK_CAPSULES]
    feet = [geom(f"{leg}_FOOT") for leg in LEGS]
    return RobotGeometry.from_parts(
        haa=[model.body_pos[body(f"{leg}_HIP")] for leg in LEGS],
        hfe=[model.body_pos[body(f"{leg}_THIGH")] for leg in LEGS],
        kfe=[model.body_pos[body(f"{leg}_SHANK")] for leg in LEGS],
        foot_center=[model.geom_pos[g] for g in feet],
        foot_radius=[model.geom_size[g, 0] for g in feet],
        thigh=thigh,
        shank=shank,
        trunk=trunk,
    )
