"""RMPflow pullback and resolve: reference, the single-leaf identity, composition, optimality, bad input."""

import numpy as np
import pytest
import torch

from warp_quad import rmp
from warp_quad.rmp import reference as ref

DIMS = [(k, n) for k in (1, 2, 3) for n in (1, 2, 3)]


def _spd(B, k, gen, floor=0.2):
    A = torch.randn(B, k, k, generator=gen)
    return A @ A.transpose(1, 2) + floor * torch.eye(k)


def _leaf(B, k, n, seed):
    gen = torch.Generator().manual_seed(seed)
    J = torch.randn(B, k, n, generator=gen)
    return J, torch.randn(B, k, generator=gen), torch.randn(B, k, generator=gen), _spd(B, k, gen)


@pytest.mark.parametrize("k, n", DIMS)
def test_pullback_matches_reference(k, n):
    J, jdq, a, M = _leaf(64, k, n, seed=10 * k + n)
    f, M_root = rmp.pullback(J, jdq, a, M)
    f_ref, M_ref = ref.pullback(J.double(), jdq.double(), a.double(), M.double())
    assert f.shape == (64, n) and M_root.shape == (64, n, n)
    torch.testing.assert_close(f.double(), f_ref, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(M_root.double(), M_ref, rtol=1e-5, atol=1e-5)
    # J^T M J of an SPD M is symmetric positive semi-definite
    torch.testing.assert_close(M_root, M_root.transpose(1, 2), rtol=0, atol=1e-5)
    assert torch.linalg.eigvalsh(M_root.double()).min() >= -1e-5


@pytest.mark.parametrize("n", [1, 2, 3])
def test_resolve_matches_a_dense_solve(n):
    gen = torch.Generator().manual_seed(n)
    M = _spd(64, n, gen)
    f = torch.randn(64, n, generator=gen)
    for reg in (0.0, 1e-3, 0.5):
        qdd = rmp.resolve(f, M, reg=reg)
        torch.testing.assert_close(qdd.double(), ref.resolve(f.double(), M.double(), reg), rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("k, n", [(1, 3), (2, 3), (3, 3), (1, 2), (2, 2), (1, 1)])
def test_single_full_rank_leaf_is_reproduced(k, n):
    """J qdd + Jdot qd == a for one leaf with full row rank (k <= n), as reg -> 0."""
    J, jdq, a, M = _leaf(64, k, n, seed=k + 7 * n)
    J = 0.5 * J + 2.0 * torch.eye(k, n)  # singular values in ~[1, 3]: well conditioned
    f, M_root = rmp.pullback(J, jdq, a, M)
    reg = 0.0 if k == n else 1e-6  # k < n: M_root is singular; the regularised solve tends to the min-norm one
    qdd = rmp.resolve(f, M_root, reg=reg)
    achieved = torch.einsum("bkn,bn->bk", J, qdd) + jdq
    torch.testing.assert_close(achieved, a, rtol=1e-3, atol=1e-3)


def test_pulling_back_twice_equals_pulling_back_once_through_the_composed_map():
    B, k, m, n = 64, 3, 2, 3
    gen = torch.Generator().manual_seed(5)
    J2 = torch.randn(B, k, m, generator=gen) + torch.eye(k, m)  # leaf <- middle node
    J1 = torch.randn(B, m, n, generator=gen)  # middle node <- root
    c2 = torch.randn(B, k, generator=gen)  # Jdot2 (J1 qd)
    c1 = torch.randn(B, m, generator=gen)  # Jdot1 qd
    a = torch.randn(B, k, generator=gen)
    M = _spd(B, k, gen)
    f_mid, M_mid = rmp.pullback(J2, c2, a, M)
    a_mid = rmp.resolve(f_mid, M_mid, reg=0.0)  # the middle node's natural form [f_mid, M_mid] as (a_mid, M_mid)
    f_twice, M_twice = rmp.pullback(J1, c1, a_mid, M_mid)
    J = J2 @ J1
    f_once, M_once = rmp.pullback(J, c2 + torch.einsum("bkm,bm->bk", J2, c1), a, M)
    torch.testing.assert_close(f_twice, f_once, rtol=1e-3, atol=1e-3)
    torch.testing.assert_close(M_twice, M_once, rtol=1e-4, atol=1e-4)


def test_resolve_of_summed_leaves_minimises_the_weighted_residual():
    """qdd = argmin sum_i |J_i qdd + Jdot_i qd - a_i|^2_{M_i} + reg |qdd|^2: the gradient vanishes there."""
    B, n, reg = 32, 3, 1e-2
    leaves = [_leaf(B, k, n, seed=100 + k) for k in (1, 2, 3)]
    f_sum, M_sum = torch.zeros(B, n), torch.zeros(B, n, n)
    for J, jdq, a, M in leaves:
        f, M_root = rmp.pullback(J, jdq, a, M)
        f_sum, M_sum = f_sum + f, M_sum + M_root
    qdd = rmp.resolve(f_sum, M_sum, reg=reg).double()
    grad = reg * qdd
    for J, jdq, a, M in leaves:
        J, jdq, a, M = J.double(), jdq.double(), a.double(), M.double()
        residual = torch.einsum("bkn,bn->bk", J, qdd) + jdq - a
        grad = grad + torch.einsum("bkn,bkl,bl->bn", J, M, residual)
    scale = torch.linalg.vector_norm(f_sum.double(), dim=1, keepdim=True)
    assert (grad.abs() <= 1e-4 * scale + 1e-5).all()


def test_resolve_is_finite_for_a_zero_or_singular_metric():
    f = torch.tensor([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    M = torch.zeros(3, 3, 3)
    M[2] = torch.outer(torch.tensor([1.0, 1.0, 0.0]), torch.tensor([1.0, 1.0, 0.0]))
    for reg in (0.0, 1e-3):
        assert torch.isfinite(rmp.resolve(f, M, reg=reg)).all()
    torch.testing.assert_close(rmp.resolve(f, M, reg=1e-3)[0], f[0] / 1e-3)


def test_algebra_numpy_in_numpy_out_and_float64_accepted():
    J, jdq, a, M = (x.double().numpy() for x in _leaf(8, 2, 3, seed=1))
    f, M_root = rmp.pullback(J, jdq, a, M)
    assert isinstance(f, np.ndarray) and f.dtype == np.float32 and M_root.shape == (8, 3, 3)


def test_algebra_rejects_bad_input():
    J, jdq, a, M = _leaf(4, 2, 3, seed=0)
    with pytest.raises(rmp.RMPInputError, match=r"k, n in 1..3"):
        rmp.pullback(torch.zeros(4, 4, 3), torch.zeros(4, 4), torch.zeros(4, 4), torch.zeros(4, 4, 4))
    with pytest.raises(rmp.RMPInputError, match=r"M must have shape \(B, 2, 2\)"):
        rmp.pullback(J, jdq, a, torch.zeros(4, 3, 3))
    with pytest.raises(rmp.RMPInputError, match=r"Jdot_qd must have shape \(B, 2\)"):
        rmp.pullback(J, torch.zeros(4, 3), a, M)
    with pytest.raises(rmp.RMPInputError, match=r"n in 1..3"):
        rmp.resolve(torch.zeros(4, 4), torch.zeros(4, 4, 4))
    with pytest.raises(rmp.RMPInputError, match=r"M_root must have shape \(B, 3, 3\)"):
        rmp.resolve(torch.zeros(4, 3), torch.zeros(4, 2, 2))
    with pytest.raises(rmp.RMPInputError, match="reg must be"):
        rmp.resolve(torch.zeros(4, 3), torch.zeros(4, 3, 3), reg=-1.0)
    with pytest.raises(rmp.RMPInputError, match="NaN"):
        rmp.resolve(torch.full((4, 3), float("inf")), torch.zeros(4, 3, 3))
