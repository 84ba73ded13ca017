"""Building the simulation: N replicated ANYmal C worlds on a ground plane, the MuJoCo Warp solver, and the
standing centre of mass that places the centre-of-mass target at reset."""

from __future__ import annotations

import numpy as np
import warp as wp

import newton
from newton.solvers import SolverMuJoCo

from warp_quad.env.config import EnvConfig, SimConfig
from warp_quad.env.robot import RobotLayout, load_robot_builder

GROUND_FRICTION = 0.5


def build_model(cfg: EnvConfig, device: wp.context.Device) -> newton.Model:
    """`cfg.num_envs` copies of the robot, one per Newton world, and a shared ground plane."""
    robot = load_robot_builder(cfg.asset, self_collisions=cfg.sim.self_collisions)
    builder = newton.ModelBuilder()
    SolverMuJoCo.register_custom_attributes(builder)
    builder.replicate(robot, cfg.num_envs)
    # MuJoCo uses the larger friction of a contact pair: keep the ground below the robot's so that the robot's
    # (randomised) friction is the one that acts
    builder.add_ground_plane(cfg=newton.ModelBuilder.ShapeConfig(mu=GROUND_FRICTION))
    return builder.finalize(device=device)


def make_solver(model: newton.Model, sim: SimConfig) -> SolverMuJoCo:
    solver = SolverMuJoCo(
        model,
        njmax=sim.njmax,
        nconmax=sim.nconmax,
        iterations=sim.solver_iterations,
        ls_iterations=sim.ls_iterations,
        cone=sim.cone,
        impratio=sim.impratio,
    )
    quiet_iteration_warnings(solver)
    return solver


def quiet_iteration_warnings(solver: SolverMuJoCo) -> None:
    """Hitting the solver's iteration caps is expected in RL-sized solves; capacity overflows still warn."""
    import mujoco_warp as mjw

    opt = solver.mjw_model.opt
    opt.warn_overflow = int(opt.warn_overflow) & ~int(mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS)


def quat_rotate_np(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v [..., 3] by quaternions q [..., 4] (x, y, z, w), numpy."""
    xyz, w = q[..., :3], q[..., 3:4]
    t = 2.0 * np.cross(xyz, v)
    return v + w * t + np.cross(xyz, t)


def standing_com_offset(model: newton.Model, layout: RobotLayout, default_q: np.ndarray) -> np.ndarray:
    """Robot centre of mass in the trunk frame, standing pose, computed with Newton's own FK on world 0."""
    L = layout
    q = model.joint_q.numpy()
    q[L.root_coord : L.root_coord + 7] = [0, 0, 0, 0, 0, 0, 1]
    q[L.joint_coord.ravel()] = default_q.ravel()
    body_q = wp.zeros(model.body_count, dtype=wp.transform)
    fk_state = type("FKState", (), {})()
    fk_state.body_q = body_q
    fk_state.body_qd = wp.zeros(model.body_count, dtype=wp.spatial_vector)
    newton.eval_fk(model, wp.array(q, dtype=float), model.joint_qd, fk_state)
    X = body_q.numpy()[: L.bodies_per_world]
    mass = model.body_mass.numpy()[: L.bodies_per_world]
    com_local = model.body_com.numpy()[: L.bodies_per_world]
    points = X[:, :3] + quat_rotate_np(X[:, 3:], com_local)
    return (mass[:, None] * np.array(points)).sum(0) / mass.sum()
