"""Our ANYmal C description: names, masses, and agreement between Newton and plain MuJoCo."""

import mujoco
import newton
import numpy as np
import pytest
from newton.solvers import SolverMuJoCo

from warp_quad.env.robot import (
    BODY_NAMES,
    JOINT_NAMES,
    AssetError,
    RobotLayout,
    load_robot_builder,
    standing_base_height,
)

URDF_TOTAL_MASS = 52.13485  # docs/ROBOT.md, "Mass"


@pytest.fixture(scope="module")
def newton_model(asset_path):
    builder = newton.ModelBuilder()
    SolverMuJoCo.register_custom_attributes(builder)
    builder.replicate(load_robot_builder(asset_path), 2)
    builder.add_ground_plane()
    return builder.finalize(device="cpu")


def test_mujoco_loads_asset_with_expected_names_and_mass(asset_path):
    m = mujoco.MjModel.from_xml_path(asset_path)
    assert m.nbody == 14  # world + 13
    hinges = [m.joint(i).name for i in range(m.njnt) if m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert tuple(hinges) == JOINT_NAMES
    assert {m.body(i).name for i in range(1, m.nbody)} == set(BODY_NAMES)
    assert m.body_mass.sum() == pytest.approx(URDF_TOTAL_MASS, abs=1e-3)
    assert m.ngeom == 15 and not any(m.geom_type[i] == mujoco.mjtGeom.mjGEOM_MESH for i in range(m.ngeom))


def test_newton_total_mass_matches_after_finalize(newton_model):
    layout = RobotLayout(newton_model)
    per_world = newton_model.body_mass.numpy()[: layout.bodies_per_world]
    assert per_world.sum() == pytest.approx(URDF_TOTAL_MASS, abs=1e-3)
    assert layout.bodies_per_world == 13 and layout.dofs_per_world == 18


def test_layout_maps_joints_and_shapes_by_name(newton_model):
    layout = RobotLayout(newton_model)
    q_start = newton_model.joint_q_start.numpy()
    labels = [s.rsplit("/", 1)[-1] for s in newton_model.joint_label[: layout.joints_per_world]]
    for leg_i, leg in enumerate(("LF", "RF", "LH", "RH")):
        for j_i, j in enumerate(("HAA", "HFE", "KFE")):
            assert layout.joint_coord[leg_i, j_i] == q_start[labels.index(f"{leg}_{j}")]
    shape_labels = newton_model.shape_label
    assert shape_labels[layout.foot_shapes[2]].endswith("LH_FOOT")
    assert shape_labels[layout.trunk_shapes[0]].endswith("base_box")


def test_standing_height_matches_facts(newton_model):
    geometry = RobotLayout(newton_model).leg_geometry(newton_model)
    assert standing_base_height(geometry) == pytest.approx(
        0.5488, abs=5e-4
    )  # docs/ROBOT.md, "Standing pose and heights"


def test_newton_and_mujoco_agree_on_leg_mass_matrix(asset_path, newton_model):
    """The 12x12 leg block of the joint-space inertia at random poses, Newton's CRBA vs MuJoCo's mj_fullM."""
    layout = RobotLayout(newton_model)
    m = mujoco.MjModel.from_xml_path(asset_path)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    leg_qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in JOINT_NAMES])
    leg_dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in JOINT_NAMES])
    newton_dof = layout.joint_dof.ravel()
    for _ in range(3):
        legs = rng.uniform(-1.0, 1.0, 12)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        d.qpos[:] = 0
        d.qpos[2] = 0.6
        d.qpos[3:7] = [quat[3], quat[0], quat[1], quat[2]]  # MuJoCo wxyz
        d.qpos[leg_qpos] = legs
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)

        q = newton_model.joint_q.numpy().reshape(2, layout.coords_per_world)
        q[0, layout.root_coord : layout.root_coord + 7] = [0, 0, 0.6, *quat]
        q[0, layout.joint_coord.ravel()] = legs
        state = newton_model.state()
        state.joint_q.assign(q.ravel())
        newton.eval_fk(newton_model, state.joint_q, state.joint_qd, state)
        H = newton.eval_mass_matrix(newton_model, state).numpy()[0]
        np.testing.assert_allclose(
            H[np.ix_(newton_dof, newton_dof)], full[np.ix_(leg_dof, leg_dof)], rtol=1e-4, atol=1e-5
        )


def test_missing_asset_is_a_clear_error(tmp_path):
    with pytest.raises(AssetError, match="not found"):
        load_robot_builder(tmp_path / "nope.xml")
