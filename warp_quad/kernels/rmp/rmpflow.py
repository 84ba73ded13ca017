"""RMPflow algebra as `@wp.func`s (docs/RMP.md, "Algebra"): pullback of a leaf to a 3-DOF root and the resolve.

Resolve choice: the regularised solve qdd = (M + lambda I)^-1 f, by a 3x3 Cholesky factorisation.
It is the exact minimiser of  sum_i |J_i qdd + Jdot_i qd - a_i|^2_{M_i} + lambda |qdd|^2, i.e. an extra
"zero joint acceleration" leaf with metric lambda I. It is smooth in M (no eigenvector branches, which the
spec warns about where M ~ I at the target) and makes a leaf whose metric fades to zero fade its acceleration
too, instead of keeping full authority as a pseudo-inverse would. lambda is absolute (metric units).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

PIVOT_REL_FLOOR = wp.constant(1.0e-7)
"""Cholesky pivots are floored at this fraction of the largest diagonal entry (float32 epsilon scale), so a
numerically singular M + lambda I (lambda = 0, or lambda far below float32 resolution of M) stays finite."""


@wp.func
def pullback_vector(J: wp.mat33, jdot_qd: wp.vec3, a: wp.vec3, M: wp.mat33):
    """One leaf's contribution (f, M_root) = (J^T M (a - Jdot qd), J^T M J); rows/cols past k, n are zero."""
    Jt = wp.transpose(J)
    f = Jt * (M * (a - jdot_qd))
    M_root = Jt * M * J
    return f, M_root


@wp.func
def pullback_scalar(j: wp.vec3, jdot_qd: float, a: float, m: float):
    """Pullback of a scalar (k = 1) leaf with Jacobian row j: (j m (a - Jdot qd), m j j^T)."""
    f = j * (m * (a - jdot_qd))
    M_root = m * wp.outer(j, j)
    return f, M_root


@wp.func
def resolve_regularised(f: wp.vec3, M: wp.mat33, reg: float):
    """qdd = (M + reg I)^-1 f for symmetric M (lower triangle read), by Cholesky with floored pivots."""
    a00 = M[0, 0] + reg
    a11 = M[1, 1] + reg
    a22 = M[2, 2] + reg
    floor = PIVOT_REL_FLOOR * wp.max(wp.max(wp.abs(a00), wp.abs(a11)), wp.abs(a22)) + 1.0e-30
    l00 = wp.sqrt(wp.max(a00, floor))
    l10 = M[1, 0] / l00
    l20 = M[2, 0] / l00
    l11 = wp.sqrt(wp.max(a11 - l10 * l10, floor))
    l21 = (M[2, 1] - l20 * l10) / l11
    l22 = wp.sqrt(wp.max(a22 - l20 * l20 - l21 * l21, floor))
    # forward substitution L y = f, back substitution L^T x = y
    y0 = f[0] / l00
    y1 = (f[1] - l10 * y0) / l11
    y2 = (f[2] - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return wp.vec3(x0, x1, x2)
