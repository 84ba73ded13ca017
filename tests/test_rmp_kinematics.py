"""Leg forward kinematics in the trunk frame.

Against the figures of docs/ROBOT.md, finite differences, the reference and Newton's eval_fk."""

import numpy as np
import pytest
import torch

from warp_quad import rmp
from warp_quad.rmp import reference as ref

GEOM = ref.anymal_c_geometry()
DEFAULT_Q = torch.tensor([[0.0, 0.4, -0.8], [0.0, 0.4, -0.8], [0.0, -0.4, 0.8], [0.0, -0.4, 0.8]])
SIGNS = torch.tensor([[1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [-1.0, 1.0, 1.0], [-1.0, -1.0, 1.0]])  # sx, sy, 1


def _random_q(N, seed, spread=0.8):
    gen = torch.Generator().manual_seed(seed)
    return DEFAULT_Q + spread * torch.randn(N, 4, 3, generator=gen), 3.0 * torch.randn(N, 4, 3, generator=gen)


def test_fk_reproduces_the_facts_figures():
    """docs/ROBOT.md, "Joints" (q = 0) and "Standing pose and heights", mirrored per leg."""
    kin = rmp.leg_forward_kinematics(torch.stack((torch.zeros(4, 3), DEFAULT_Q)), GEOM)
    zero, stance = 0, 1
    torch.testing.assert_close(kin.hfe_position[zero], SIGNS * torch.tensor([0.3598, 0.18781, 0.0]), atol=1e-5, rtol=0)
    torch.testing.assert_close(
        kin.kfe_position[zero], SIGNS * torch.tensor([0.3598, 0.28811, -0.285]), atol=1e-5, rtol=0
    )
    torch.testing.assert_close(kin.foot[zero], SIGNS * torch.tensor([0.44775, 0.30116, -0.60047]), atol=1e-5, rtol=0)
    torch.testing.assert_close(
        kin.kfe_position[stance], SIGNS * torch.tensor([0.24882, 0.28811, -0.26250]), atol=1e-4, rtol=0
    )
    torch.testing.assert_close(kin.foot[stance], SIGNS * torch.tensor([0.45267, 0.30116, -0.51882]), atol=1e-4, rtol=0)


def test_fk_matches_reference():
    q, qd = _random_q(32, seed=0)
    kin = rmp.leg_forward_kinematics(q, GEOM, qd=qd)
    want = ref.leg_kinematics(q.double(), qd.double(), ref.geometry_tensors(GEOM, torch.float64))
    for field in rmp.LegKinematics._fields:
        torch.testing.assert_close(getattr(kin, field).double(), want[field], atol=2e-6, rtol=1e-5, msg=field)


def test_fk_jacobians_match_finite_differences():
    q, _ = _random_q(16, seed=1)
    h = 1e-3
    kin = rmp.leg_forward_kinematics(q, GEOM)
    points = ("foot", "thigh_a", "thigh_b", "shank_a", "shank_b")
    for j in range(3):
        step = torch.zeros(3)
        step[j] = h
        plus = rmp.leg_forward_kinematics(q + step, GEOM)
        minus = rmp.leg_forward_kinematics(q - step, GEOM)
        for name in points:
            fd = (getattr(plus, name).double() - getattr(minus, name).double()) / (2 * h)
            jac = getattr(kin, name + "_jacobian")[..., j].double()
            # float32 rounding / (2h) ~ 1e-4, truncation ~ h^2
            torch.testing.assert_close(jac, fd, atol=3e-4, rtol=0, msg=f"{name} column {j}")
    # thigh points do not move with the knee
    assert torch.equal(kin.thigh_a_jacobian[..., 2], torch.zeros(16, 4, 3))


def test_foot_bias_acceleration_is_the_second_derivative_along_qd():
    """Jdot qd = d^2/dtau^2 foot(q + tau qd) at tau = 0 (central second difference in float64)."""
    q, qd = _random_q(16, seed=2)
    kin = rmp.leg_forward_kinematics(q, GEOM, qd=qd)
    g64 = ref.geometry_tensors(GEOM, torch.float64)
    q64, qd64, h = q.double(), qd.double(), 1e-4
    foot = lambda tau: ref.leg_kinematics(q64 + tau * qd64, qd64, g64)["foot"]  # noqa: E731
    fd = (foot(h) - 2 * foot(0.0) + foot(-h)) / h**2
    scale = fd.abs().max()
    torch.testing.assert_close(kin.foot_bias_acceleration.double(), fd, atol=1e-5 * scale, rtol=1e-4)
    # without qd it is zero
    assert torch.equal(rmp.leg_forward_kinematics(q, GEOM).foot_bias_acceleration, torch.zeros(16, 4, 3))


def test_fk_rejects_bad_input():
    with pytest.raises(rmp.RMPInputError, match=r"q must have shape \(B, 4, 3\)"):
        rmp.leg_forward_kinematics(torch.zeros(2, 3, 3), GEOM)
    bad = dict(GEOM)
    bad["kfe_origin"] = np.zeros((3, 3))
    with pytest.raises(rmp.RMPInputError, match="kfe_origin.*shape"):
        rmp.leg_forward_kinematics(torch.zeros(2, 4, 3), bad)
    del bad["kfe_origin"]
    with pytest.raises(rmp.RMPInputError, match="lacks field 'kfe_origin'"):
        rmp.leg_forward_kinematics(torch.zeros(2, 4, 3), bad)


@pytest.fixture(scope="module")
def newton_robot():
    newton = pytest.importorskip("newton")
    from warp_quad.env import robot
    from warp_quad.env.config import default_asset_path

    builder = newton.ModelBuilder()
    builder.replicate(robot.load_robot_builder(default_asset_path()), 1)
    model = builder.finalize(device="cpu")
    layout = robot.RobotLayout(model)
    return newton, model, layout, layout.leg_geometry(model)


def test_reference_geometry_matches_the_asset(newton_robot):
    _, _, _, asset = newton_robot
    for name in rmp.GEOMETRY_FIELDS:
        if name in ("thigh_a", "thigh_b", "shank_a", "shank_b", "trunk_a", "trunk_b"):
            continue  # compared below as unordered end points
        np.testing.assert_allclose(getattr(asset, name), GEOM[name], atol=1e-6, err_msg=name)
    for part in ("thigh", "shank", "trunk"):
        a, b = getattr(asset, part + "_a"), getattr(asset, part + "_b")
        same = np.abs(a - GEOM[part + "_a"]).max(1) + np.abs(b - GEOM[part + "_b"]).max(1)
        swapped = np.abs(a - GEOM[part + "_b"]).max(1) + np.abs(b - GEOM[part + "_a"]).max(1)
        assert (np.minimum(same, swapped) < 1e-6).all(), part


def test_fk_matches_newton_eval_fk(newton_robot):
    """Body origins and foot / capsule points against Newton's FK of assets/anymal_c.xml (base at the identity)."""
    newton, model, layout, asset = newton_robot
    import warp as wp

    q, _ = _random_q(1, seed=3, spread=1.0)
    joint_q = model.joint_q.numpy().copy()
    joint_q[layout.root_coord : layout.root_coord + 7] = [0, 0, 0, 0, 0, 0, 1]
    joint_q[layout.joint_coord] = q[0].numpy()
    state = model.state()
    newton.eval_fk(model, wp.array(joint_q, dtype=float), model.joint_qd, state)
    body_q = state.body_q.numpy()
    shape_tf = model.shape_transform.numpy()

    def world(body, local):
        tf = wp.transform(wp.vec3(*body_q[body][:3]), wp.quat(*body_q[body][3:]))
        return np.array(wp.transform_point(tf, wp.vec3(*np.asarray(local, dtype=float))))

    kin = rmp.leg_forward_kinematics(q, asset)
    for i in range(4):
        thigh_body, shank_body = layout.leg_bodies[i, 1], layout.leg_bodies[i, 2]
        np.testing.assert_allclose(kin.hfe_position[0, i].numpy(), body_q[thigh_body][:3], atol=1e-5)
        np.testing.assert_allclose(kin.kfe_position[0, i].numpy(), body_q[shank_body][:3], atol=1e-5)
        foot_local = shape_tf[layout.foot_shapes[i]][:3]
        np.testing.assert_allclose(kin.foot[0, i].numpy(), world(shank_body, foot_local), atol=1e-5)
        np.testing.assert_allclose(kin.shank_b[0, i].numpy(), world(shank_body, asset.shank_b[i]), atol=1e-5)
        np.testing.assert_allclose(kin.thigh_a[0, i].numpy(), world(thigh_body, asset.thigh_a[i]), atol=1e-5)
