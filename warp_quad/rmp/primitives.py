"""The RMP building blocks, batched: target and collision leaves, segment closest points, pullback and resolve."""

from __future__ import annotations

import math

import warp as wp

from warp_quad.kernels.rmp.batched import (
    closest_points_kernel,
    collision_rmp_kernel,
    pullback_kernel,
    resolve_kernel,
    target_rmp_kernel,
)
from warp_quad.rmp.batching import _Batch, _launch, _wp
from warp_quad.rmp.params import DEFAULT_RESOLVE_REG, CollisionRMPParams, RMPInputError, TargetRMPParams


def target_rmp(x, xd, x0, params: TargetRMPParams | None = None):
    """Target RMP: x, xd, x0 (B, 3) -> a (B, 3), M (B, 3, 3)."""
    params = params or TargetRMPParams()
    b = _Batch("target_rmp")
    x, xd, x0 = b.add("x", x, (3,)), b.add("xd", xd, (3,)), b.add("x0", x0, (3,))
    a, metric = b.empty(3), b.empty(3, 3)
    _launch(
        target_rmp_kernel,
        b.batch,
        [_wp(x, wp.vec3), _wp(xd, wp.vec3), _wp(x0, wp.vec3), params.to_warp(), _wp(a, wp.vec3), _wp(metric, wp.mat33)],
        b.device,
    )
    return b.finish(a, metric)


def collision_rmp(x, xd, params: CollisionRMPParams | None = None):
    """Collision RMP on a capsule clearance x (dist minus radii; the leaf subtracts params.margin and clamps at 0)
    and its rate xd, both (B,) -> a (B,), m (B,)."""
    params = params or CollisionRMPParams()
    b = _Batch("collision_rmp")
    x, xd = b.add("x", x, ()), b.add("xd", xd, ())
    a, m = b.empty(), b.empty()
    _launch(collision_rmp_kernel, b.batch, [_wp(x), _wp(xd), params.to_warp(), _wp(a), _wp(m)], b.device)
    return b.finish(a, m)


def closest_points(p1, q1, p2, q2):
    """Closest points of segments p1-q1 and p2-q2, each (B, 3): s, t in [0, 1] and the distance dist = |c1 - c2|
    between c1 = p1 + s (q1 - p1) and c2 = p2 + t (q2 - p2), all (B,)."""
    b = _Batch("closest_points")
    pts = [b.add(n, v, (3,)) for n, v in (("p1", p1), ("q1", q1), ("p2", p2), ("q2", q2))]
    s, t, dist = b.empty(), b.empty(), b.empty()
    _launch(closest_points_kernel, b.batch, [*(_wp(p, wp.vec3) for p in pts), _wp(s), _wp(t), _wp(dist)], b.device)
    return b.finish(s, t, dist)


def pullback(J, Jdot_qd, a, M):
    """RMPflow pullback of one leaf: J (B, k, n), Jdot_qd (B, k), a (B, k), M (B, k, k), k and n in 1..3 ->
    f = J^T M (a - Jdot_qd) (B, n), M_root = J^T M J (B, n, n). Sum the results of several leaves."""
    b = _Batch("pullback")
    J = b.add("J", J, (None, None))
    k, n = J.shape[1], J.shape[2]
    if not (1 <= k <= 3 and 1 <= n <= 3):
        raise RMPInputError(f"pullback: J must be (B, k, n) with k, n in 1..3, got {tuple(J.shape)}")
    Jdot_qd, a, M = b.add("Jdot_qd", Jdot_qd, (k,)), b.add("a", a, (k,)), b.add("M", M, (k, k))
    f, M_root = b.empty(n), b.empty(n, n)
    _launch(pullback_kernel, b.batch, [_wp(J), _wp(Jdot_qd), _wp(a), _wp(M), _wp(f), _wp(M_root)], b.device)
    return b.finish(f, M_root)


def resolve(f, M_root, reg: float = DEFAULT_RESOLVE_REG):
    """qdd = (M_root + reg I)^-1 f: f (B, n), M_root (B, n, n) symmetric, n in 1..3 -> qdd (B, n).

    reg = 0 is an exact solve for positive definite M_root; a singular M_root then gives large but finite values
    (pivots are floored at 1e-7 of the largest diagonal entry)."""
    if not isinstance(reg, (int, float)) or isinstance(reg, bool) or not math.isfinite(reg) or reg < 0:
        raise RMPInputError(f"resolve: reg must be a finite number >= 0, got {reg!r}")
    b = _Batch("resolve")
    f = b.add("f", f, (None,))
    n = f.shape[1]
    if not 1 <= n <= 3:
        raise RMPInputError(f"resolve: f must be (B, n) with n in 1..3, got {tuple(f.shape)}")
    M_root = b.add("M_root", M_root, (n, n))
    qdd = b.empty(n)
    _launch(resolve_kernel, b.batch, [_wp(f), _wp(M_root), float(reg), _wp(qdd)], b.device)
    return b.finish(qdd)
