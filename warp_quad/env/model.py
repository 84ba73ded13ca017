"""Building the simulation: N replicated ANYmal C worlds on a ground plane, the MuJoCo Warp solver, and the
standing centre of mass that places the centre-of-mass target at reset."""

from __future__ import annotations

import warnings

import newton
import numpy as np
import warp as wp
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


# Most contacts MuJoCo makes for one geom pair, by the pair's types (unordered): a box on a plane touches at its 4
# corners, two boxes at up to 8, capsules along a line at 2 points, anything with a sphere at 1.
MAX_CONTACTS_PER_PAIR = {
    frozenset({"PLANE", "SPHERE"}): 1,
    frozenset({"PLANE", "CAPSULE"}): 2,
    frozenset({"PLANE", "BOX"}): 4,
    frozenset({"SPHERE"}): 1,
    frozenset({"SPHERE", "CAPSULE"}): 1,
    frozenset({"SPHERE", "BOX"}): 1,
    frozenset({"CAPSULE"}): 2,
    frozenset({"CAPSULE", "BOX"}): 2,
    frozenset({"BOX"}): 8,
}
MOST_CONTACTS_PER_PAIR = 8  # pair types not in the table (meshes, ...) are counted at the box-box maximum


def capacity_overflow_bits() -> int:
    """The solver's overflow bits that mean contacts or constraint rows were dropped this step."""
    import mujoco_warp as mjw

    kinds = mjw.OverflowType
    return int(
        kinds.NEFC
        | kinds.NJMAX_NNZ
        | kinds.BROADPHASE
        | kinds.NARROWPHASE
        | SolverMuJoCo.OverflowBits.SOLVER_NCONMAX
        | SolverMuJoCo.OverflowBits.CONTACT_PIPELINE
    )


def worst_case_contacts(solver: SolverMuJoCo) -> tuple[int, int]:
    """(contacts, constraint rows) one world can need at most: every candidate geom pair of MuJoCo's collision
    filter touching at once (a fallen, tangled robot), plus the joint-limit and equality rows."""
    import mujoco

    mj_model, mjw_model = solver.mj_model, solver.mjw_model
    geom_type = mjw_model.geom_type.numpy()
    type_name = lambda g: mujoco.mjtGeom(int(geom_type[g])).name.removeprefix("mjGEOM_")  # noqa: E731
    contacts = sum(
        MAX_CONTACTS_PER_PAIR.get(frozenset({type_name(a), type_name(b)}), MOST_CONTACTS_PER_PAIR)
        for a, b in mjw_model.nxn_geom_pair_filtered.numpy()
    )
    condim = int(mj_model.geom_condim.max(initial=1))
    elliptic = mj_model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    rows_per_contact = condim if elliptic else max(1, 2 * (condim - 1))
    equality_rows = {int(mujoco.mjtEq.mjEQ_CONNECT): 3, int(mujoco.mjtEq.mjEQ_WELD): 6}
    other_rows = int(mj_model.jnt_limited.sum()) + sum(equality_rows.get(int(t), 1) for t in mj_model.eq_type)
    return contacts, contacts * rows_per_contact + other_rows


def make_solver(model: newton.Model, sim: SimConfig) -> SolverMuJoCo:
    solver = SolverMuJoCo(
        model,
        njmax=sim.njmax,
        nconmax=sim.nconmax,
        iterations=sim.solver_iterations,
        ls_iterations=sim.ls_iterations,
        tolerance=sim.solver_tolerance,
        ls_tolerance=sim.ls_tolerance,
        cone=sim.cone,
        impratio=sim.impratio,
    )
    quiet_iteration_warnings(solver)
    contacts, rows = worst_case_contacts(solver)
    if sim.nconmax < contacts or sim.njmax < rows:
        warnings.warn(
            f"sim.nconmax={sim.nconmax} / sim.njmax={sim.njmax} are below this asset's worst case of {contacts} "
            f"contacts / {rows} constraint rows per world: overflows are counted in info['contact_overflow']",
            stacklevel=3,
        )
    return solver


def quiet_iteration_warnings(solver: SolverMuJoCo) -> None:
    """No per-step console lines from the solver: hitting its iteration caps is expected in RL-sized solves, and
    capacity overflows are counted per world by the env (info['contact_overflow']) and warned about once by training."""
    import mujoco_warp as mjw

    opt = solver.mjw_model.opt
    quiet = mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS | capacity_overflow_bits()
    opt.warn_overflow = int(opt.warn_overflow) & ~(int(quiet) & 0xFFFF)  # the low 16 bits are MuJoCo Warp's


def solver_warm_start(solver: SolverMuJoCo) -> wp.array:
    """The solver's per-world acceleration warm start [N, nv]: part of a world's state (snapshots, clones)."""
    return solver.mjw_data.qacc_warmstart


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
