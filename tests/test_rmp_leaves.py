"""Target and collision leaf RMPs: against the torch reference, their limits, metric properties, bad input."""

import dataclasses

import numpy as np
import pytest
import torch

from warp_quad import rmp
from warp_quad.rmp import reference as ref

TP = rmp.TargetRMPParams()
CP = rmp.CollisionRMPParams()


def _target_batch(B=256, seed=0, scale=0.1):
    gen = torch.Generator().manual_seed(seed)
    x = scale * torch.randn(B, 3, generator=gen)
    xd = torch.randn(B, 3, generator=gen)
    x0 = x + scale * torch.randn(B, 3, generator=gen) * torch.logspace(-3, 1, B)[:, None]
    return x, xd, x0


@pytest.mark.parametrize("damping", ["linear", "quadratic"])
def test_target_rmp_matches_reference(damping):
    params = dataclasses.replace(TP, damping=damping)
    x, xd, x0 = _target_batch()
    a, M = rmp.target_rmp(x, xd, x0, params)
    a_ref, M_ref = ref.target_rmp(x.double(), xd.double(), x0.double(), params)
    # float32 against float64: |a| ~ kd |xd| ~ 1e2, |M| <= 3
    torch.testing.assert_close(a.double(), a_ref, rtol=1e-5, atol=1e-4)
    torch.testing.assert_close(M.double(), M_ref, rtol=1e-5, atol=1e-6)


def test_target_rmp_at_target_is_still_and_isotropic():
    x = torch.tensor([[0.1, -0.2, 0.3]])
    a, M = rmp.target_rmp(x, torch.zeros(1, 3), x.clone())
    assert torch.equal(a, torch.zeros(1, 3))
    b_mu = TP.proximity_metric_boost_scalar * TP.max_metric_scalar
    torch.testing.assert_close(M[0], b_mu * torch.eye(3), rtol=1e-6, atol=0)


def test_target_rmp_far_from_target_saturates_at_kp_and_becomes_directional():
    d = torch.tensor([[3.0, 4.0, 0.0]])  # |d| = 5 m >> eps, sigma_a, sigma_b
    a, M = rmp.target_rmp(torch.zeros(1, 3), torch.zeros(1, 3), d)
    n = d / 5.0
    assert torch.linalg.vector_norm(a) == pytest.approx(TP.accel_p_gain * 5 / (5 + TP.accel_norm_eps), rel=1e-6)
    torch.testing.assert_close(a, TP.accel_p_gain * n * 5 / (5 + TP.accel_norm_eps))
    am = TP.min_metric_alpha
    want = am * TP.max_metric_scalar * torch.eye(3) + (1 - am) * TP.min_metric_scalar * n.T @ n
    torch.testing.assert_close(M[0], want, rtol=1e-5, atol=1e-7)


def test_target_rmp_near_target_is_a_spring_of_stiffness_kp_over_eps():
    d = torch.tensor([[1e-4, -2e-4, 5e-5]])
    a, _ = rmp.target_rmp(torch.zeros(1, 3), torch.zeros(1, 3), d)
    torch.testing.assert_close(a, TP.accel_p_gain / TP.accel_norm_eps * d, rtol=1e-2, atol=0)


def test_target_rmp_damping_forms():
    xd = torch.tensor([[0.3, -0.4, 0.0]])  # |xd| = 0.5
    x = torch.zeros(1, 3)
    a_lin, _ = rmp.target_rmp(x, xd, x, TP)
    a_quad, _ = rmp.target_rmp(x, xd, x, dataclasses.replace(TP, damping="quadratic"))
    torch.testing.assert_close(a_lin, -TP.accel_d_gain * xd)
    torch.testing.assert_close(a_quad, -TP.accel_d_gain * 0.5 * xd)


def test_target_metric_is_symmetric_positive_definite():
    x, xd, x0 = _target_batch(B=512, seed=3)
    _, M = rmp.target_rmp(x, xd, x0)
    torch.testing.assert_close(M, M.transpose(1, 2), rtol=0, atol=1e-7)
    eig = torch.linalg.eigvalsh(M.double())
    # smallest eigenvalue: boost * alpha_min * mu_near (>= 0.03 with the defaults)
    assert eig.min() >= 0.99 * TP.min_metric_alpha * TP.max_metric_scalar


def _clearances(B=400, seed=0):
    gen = torch.Generator().manual_seed(seed)
    x = torch.cat([torch.zeros(8), torch.rand(B - 8, generator=gen) * 0.3])  # includes exact contact
    xd = torch.randn(B, generator=gen) * torch.logspace(-4, 1, B)
    return x, xd


def test_collision_rmp_matches_reference():
    x, xd = _clearances()
    a, m = rmp.collision_rmp(x, xd)
    a_ref, m_ref = ref.collision_rmp(x.double(), xd.double(), CP)
    scale = a_ref.abs().max()
    torch.testing.assert_close(a.double(), a_ref, rtol=1e-5, atol=1e-6 * scale)
    torch.testing.assert_close(m.double(), m_ref, rtol=1e-5, atol=1e-7)
    assert (m >= 0).all()


def test_collision_metric_vanishes_beyond_radius():
    r = CP.metric_modulation_radius
    x = torch.tensor([r, r + 1e-4, 2 * r, 10.0])
    a, m = rmp.collision_rmp(x, -torch.ones(4))  # approaching, gate ~ 1
    assert torch.equal(m, torch.zeros(4))
    assert (a > 0).all()  # the damping still brakes the approach


def test_collision_rmp_approaching_vs_receding():
    x = torch.full((2,), 0.02)
    xd = torch.tensor([-0.2, 0.2])  # approaching, receding
    a, m = rmp.collision_rmp(x, xd)
    repulsion = CP.repulsion_gain * np.exp(-0.02 / CP.repulsion_std_dev)
    assert m[0] > 0 and m[1] < 1e-6 * m[0]  # gate ~ 0 while separating
    assert a[0] > repulsion  # damping adds to the repulsion while approaching
    assert a[1] == pytest.approx(repulsion, rel=1e-6)  # and is gated off while receding


def test_collision_rmp_at_contact_and_its_growth():
    x = torch.tensor([0.0, 0.005, 0.02, 0.05, 0.1])
    a, m = rmp.collision_rmp(x, torch.zeros(5))
    assert a[0] == pytest.approx(CP.repulsion_gain, rel=1e-6)
    assert m[0] == pytest.approx(0.5 * CP.metric_scalar / CP.metric_exploder_eps, rel=1e-5)  # gate(0) = 1/2
    assert (torch.diff(a) < 0).all() and (torch.diff(m) < 0).all()


def test_collision_margin_shifts_and_clamps_the_clearance():
    shifted = dataclasses.replace(CP, margin=0.03)
    xd = torch.tensor([-0.1, -0.1, 0.05])
    a1, m1 = rmp.collision_rmp(torch.tensor([0.05, 0.01, -0.2]), xd, shifted)
    a0, m0 = rmp.collision_rmp(torch.tensor([0.02, 0.0, 0.0]), xd, CP)
    torch.testing.assert_close((a1, m1), (a0, m0))


def test_leaves_are_finite_at_degenerate_inputs():
    x = torch.tensor([0.0, 0.0, 0.0, 0.0, 1e6, -5.0])
    xd = torch.tensor([0.0, 1e6, -1e6, 1e-30, 0.0, -1e3])
    a, m = rmp.collision_rmp(x, xd)
    assert torch.isfinite(a).all() and torch.isfinite(m).all()
    big = torch.tensor([[1e6, 0.0, 0.0], [0.0, 0.0, 0.0]])
    a, M = rmp.target_rmp(big, big.flip(0), torch.zeros(2, 3))
    assert torch.isfinite(a).all() and torch.isfinite(M).all()


def test_leaf_numpy_in_numpy_out():
    a, m = rmp.collision_rmp(np.array([0.01, 0.2]), np.array([-0.1, 0.1]))  # float64 accepted
    assert isinstance(a, np.ndarray) and a.dtype == np.float32 and a.shape == (2,)
    a_t, m_t = rmp.collision_rmp(torch.tensor([0.01, 0.2]), torch.tensor([-0.1, 0.1]))
    np.testing.assert_allclose(a, a_t.numpy(), rtol=1e-6)


def test_leaves_reject_bad_input():
    with pytest.raises(rmp.RMPInputError, match=r"x0 must have shape \(B, 3\)"):
        rmp.target_rmp(torch.zeros(2, 3), torch.zeros(2, 3), torch.zeros(2, 3, 1))
    with pytest.raises(rmp.RMPInputError, match=r"xd must have shape \(B,\)"):
        rmp.collision_rmp(torch.zeros(4), torch.zeros(4, 1))
    with pytest.raises(rmp.RMPInputError, match="floating dtype"):
        rmp.collision_rmp(torch.zeros(4), torch.zeros(4, dtype=torch.int32))
    with pytest.raises(rmp.RMPInputError, match="damping must be one of"):
        rmp.TargetRMPParams(damping="cubic")
    with pytest.raises(rmp.RMPInputError, match="metric_modulation_radius must be > 0"):
        rmp.CollisionRMPParams(metric_modulation_radius=0.0)
    with pytest.raises(rmp.RMPInputError, match="min_metric_alpha must be in"):
        rmp.TargetRMPParams(min_metric_alpha=1.5)
    with pytest.raises(rmp.RMPInputError, match="finite number"):
        rmp.CollisionRMPParams(repulsion_gain=float("nan"))
