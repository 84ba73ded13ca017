"""Closest points between segments (Ericson 5.1.9): named cases, brute-force optimality, the torch reference."""

import numpy as np
import pytest
import torch

from warp_quad import rmp
from warp_quad.rmp import reference as ref


def _one(p1, q1, p2, q2):
    arrs = [np.asarray([v], dtype=np.float32) for v in (p1, q1, p2, q2)]
    s, t, d = rmp.closest_points(*arrs)
    return float(s[0]), float(t[0]), float(d[0])


@pytest.mark.parametrize(
    "case, segs, want_s, want_t, want_d",
    [
        ("crossing", ((-1, 0, 0), (1, 0, 0), (0, -1, 1), (0, 1, 1)), 0.5, 0.5, 1.0),
        ("perpendicular_T", ((0, 0, 0), (1, 0, 0), (0.3, 0.5, 0), (0.3, 2, 0)), 0.3, 0.0, 0.5),
        ("projection_outside_both_clamped", ((0, 0, 0), (1, 0, 0), (2, -1, 1), (2, 1, 1)), 1.0, 0.5, np.sqrt(2)),
        ("projection_beyond_start", ((0, 0, 0), (1, 0, 0), (-2, 1, 0), (-1, 3, 0)), 0.0, 0.0, np.sqrt(5)),
        ("parallel_disjoint", ((0, 0, 0), (1, 0, 0), (2, 1, 0), (3, 1, 0)), 1.0, 0.0, np.sqrt(2)),
        ("antiparallel_disjoint", ((0, 0, 0), (1, 0, 0), (3, 1, 0), (2, 1, 0)), 1.0, 1.0, np.sqrt(2)),
        ("both_points", ((1, 2, 3), (1, 2, 3), (1, 2, 5), (1, 2, 5)), 0.0, 0.0, 2.0),
        ("first_point", ((0.5, 1, 0), (0.5, 1, 0), (0, 0, 0), (1, 0, 0)), 0.0, 0.5, 1.0),
        ("first_point_clamped", ((2, 1, 0), (2, 1, 0), (0, 0, 0), (1, 0, 0)), 0.0, 1.0, np.sqrt(2)),
        ("second_point", ((0, 0, 0), (1, 0, 0), (0.25, 0, 2), (0.25, 0, 2)), 0.25, 0.0, 2.0),
        ("second_point_clamped", ((0, 0, 0), (1, 0, 0), (-1, 0, 1), (-1, 0, 1)), 0.0, 0.0, np.sqrt(2)),
    ],
)
def test_closest_points_named_cases(case, segs, want_s, want_t, want_d):
    s, t, d = _one(*segs)
    assert (s, t) == pytest.approx((want_s, want_t), abs=1e-6), case
    assert d == pytest.approx(want_d, abs=1e-6), case


def test_parallel_overlap_gives_a_minimising_pair():
    p1, q1, p2, q2 = (0, 0, 0), (1, 0, 0), (0.5, 1, 0), (1.5, 1, 0)
    s, t, d = _one(p1, q1, p2, q2)
    assert d == pytest.approx(1.0, abs=1e-6)
    c1 = np.array(p1) + s * (np.array(q1) - np.array(p1))
    c2 = np.array(p2) + t * (np.array(q2) - np.array(p2))
    assert np.linalg.norm(c1 - c2) == pytest.approx(1.0, abs=1e-6)
    assert 0.5 - 1e-6 <= s <= 1.0 + 1e-6  # inside the overlap


def test_coincident_and_zero_length_segments_are_finite():
    cases = [
        ((0, 0, 0), (1, 0, 0), (0, 0, 0), (1, 0, 0)),  # identical
        ((0, 0, 0), (1, 0, 0), (1, 0, 0), (0, 0, 0)),  # reversed
        ((0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0)),  # two coincident points
        ((0.2, 0, 0), (0.2, 0, 0), (0, 0, 0), (1, 0, 0)),  # point on the segment
    ]
    for segs in cases:
        s, t, d = _one(*segs)
        assert np.isfinite([s, t, d]).all() and d == pytest.approx(0.0, abs=1e-6)


def _brute_force_distance(p1, q1, p2, q2, iters=200):
    """min over s of the exact point-segment distance; f(s) is convex, so a ternary search is exact (float64)."""
    p1, q1, p2, q2 = (x.astype(np.float64) for x in (p1, q1, p2, q2))
    d1, d2 = q1 - p1, q2 - p2

    def f(s):
        c1 = p1 + s[:, None] * d1
        t = np.clip(np.einsum("bi,bi->b", c1 - p2, d2) / np.einsum("bi,bi->b", d2, d2), 0, 1)
        return np.linalg.norm(c1 - p2 - t[:, None] * d2, axis=1)

    lo, hi = np.zeros(len(p1)), np.ones(len(p1))
    for _ in range(iters):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        left = f(m1) < f(m2)
        hi = np.where(left, m2, hi)
        lo = np.where(left, lo, m1)
    return f(0.5 * (lo + hi))


@pytest.mark.parametrize("kind", ["random", "near_parallel", "nearer_parallel", "short_segments"])
def test_closest_points_match_brute_force(kind):
    rng = np.random.default_rng(1)
    B = 512
    p1 = rng.uniform(-0.5, 0.5, (B, 3))
    q1 = p1 + rng.normal(0, 0.3, (B, 3))
    p2 = rng.uniform(-0.5, 0.5, (B, 3))
    if kind == "random":
        q2 = p2 + rng.normal(0, 0.3, (B, 3))
    elif kind in ("near_parallel", "nearer_parallel"):
        # angles ~1e-4 and ~1e-6 rad: where Ericson's a e - b^2 loses all float32 digits
        noise = 1e-4 if kind == "near_parallel" else 1e-6
        q2 = p2 + (q1 - p1) * rng.uniform(-1.5, 1.5, (B, 1)) + rng.normal(0, noise, (B, 3))
    else:
        q1 = p1 + rng.normal(0, 1e-3, (B, 3))
        q2 = p2 + rng.normal(0, 0.3, (B, 3))
    p1, q1, p2, q2 = (x.astype(np.float32) for x in (p1, q1, p2, q2))
    s, t, d = rmp.closest_points(p1, q1, p2, q2)
    assert ((s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)).all()
    # the reported distance is that of the reported pair...
    c1 = p1.astype(np.float64) + s[:, None] * (q1 - p1)
    c2 = p2.astype(np.float64) + t[:, None] * (q2 - p2)
    np.testing.assert_allclose(d, np.linalg.norm(c1 - c2, axis=1), atol=2e-6)
    # ...and that pair is the minimiser (float32 tolerance on positions ~0.5 m; seen: < 5e-7)
    np.testing.assert_allclose(d, _brute_force_distance(p1, q1, p2, q2), atol=2e-6)


def test_closest_points_match_torch_reference():
    gen = torch.Generator().manual_seed(2)
    p1, q1, p2, q2 = (torch.randn(256, 3, generator=gen) for _ in range(4))
    s, t, d = rmp.closest_points(p1, q1, p2, q2)
    s_ref, t_ref = ref.closest_points(p1, q1, p2, q2)
    d_ref = torch.linalg.vector_norm(p1 + s_ref[:, None] * (q1 - p1) - p2 - t_ref[:, None] * (q2 - p2), dim=1)
    assert isinstance(s, torch.Tensor) and s.dtype == torch.float32
    torch.testing.assert_close(s, s_ref, atol=1e-5, rtol=0)
    torch.testing.assert_close(t, t_ref, atol=1e-5, rtol=0)
    torch.testing.assert_close(d, d_ref, atol=1e-6, rtol=1e-6)


def test_closest_points_rejects_bad_input():
    good = np.zeros((4, 3), np.float32)
    with pytest.raises(rmp.RMPInputError, match=r"q2 must have shape \(B, 3\)"):
        rmp.closest_points(good, good, good, np.zeros((4, 2), np.float32))
    with pytest.raises(rmp.RMPInputError, match="batch size 5"):
        rmp.closest_points(good, good, good, np.zeros((5, 3), np.float32))
    with pytest.raises(rmp.RMPInputError, match="torch"):
        rmp.closest_points(good, good, good, torch.zeros(4, 3))
    with pytest.raises(rmp.RMPInputError, match="floating dtype"):
        rmp.closest_points(good, good, good, np.zeros((4, 3), np.int64))
    with pytest.raises(rmp.RMPInputError, match="NaN"):
        rmp.closest_points(good, good, good, np.full((4, 3), np.nan, np.float32))
    with pytest.raises(rmp.RMPInputError, match="numpy.ndarray"):
        rmp.closest_points(good, good, good, [[0.0, 0.0, 0.0]] * 4)
