"""Segment and capsule geometry: closest points (Ericson 5.1.9) and the capsule clearance task map (docs/RMP.md).

Everything here is a `@wp.func`; the batched kernels that call them live in `batched.py` and `leg_rmp.py`.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

SEGMENT_DEGENERATE_SQ = wp.constant(1.0e-12)
"""Squared segment length [m^2] at or below which a segment is treated as a point (1 um)."""
PARALLEL_SIN_SQ = wp.constant(1.0e-12)
"""Relative parallel test |d1 x d2|^2 <= tol |d1|^2 |d2|^2, i.e. sin(angle) <= 1e-6: then s = 0 as Ericson does
for denom == 0 (any s of the overlap is within |d1| sin(angle) of optimal)."""
NORMAL_MIN_LENGTH = wp.constant(1.0e-6)
"""Witness-point separation [m] below which the separation direction is replaced by a fallback normal."""


@wp.func
def closest_points_segment_segment(p1: wp.vec3, q1: wp.vec3, p2: wp.vec3, q2: wp.vec3):
    """Parameters (s, t) in [0, 1]^2 of the closest points p1 + s (q1 - p1), p2 + t (q2 - p2).

    Ericson, Real-Time Collision Detection (2005), ClosestPtSegmentSegment, with degeneracy tested on squared
    lengths, the line-line parameter from cross products and a relative parallel test (float32).
    """
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = wp.dot(d1, d1)
    e = wp.dot(d2, d2)
    f = wp.dot(d2, r)
    s = float(0.0)
    t = float(0.0)
    if a <= SEGMENT_DEGENERATE_SQ:
        if e > SEGMENT_DEGENERATE_SQ:
            # first segment is a point: project it onto the second
            t = wp.clamp(f / e, 0.0, 1.0)
    else:
        c = wp.dot(d1, r)
        if e <= SEGMENT_DEGENERATE_SQ:
            # second segment is a point: project it onto the first
            s = wp.clamp(-c / a, 0.0, 1.0)
        else:
            b = wp.dot(d1, d2)
            # Ericson's denom = a e - b^2 and numerator b f - c e, written with cross products (Lagrange identity):
            # in float32 a e - b^2 cancels catastrophically for nearly parallel segments, |d1 x d2|^2 does not
            n = wp.cross(d1, d2)
            denom = wp.dot(n, n)
            if denom > PARALLEL_SIN_SQ * a * e:
                s = wp.clamp(wp.dot(n, wp.cross(d2, r)) / denom, 0.0, 1.0)
            # else parallel: keep s = 0, any point of the overlap is a minimiser
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = wp.clamp(-c / a, 0.0, 1.0)
            elif t > 1.0:
                t = 1.0
                s = wp.clamp((b - c) / a, 0.0, 1.0)
    return s, t


@wp.func
def any_perpendicular(v: wp.vec3):
    """A unit vector perpendicular to v (+z when v is zero)."""
    n = wp.vec3(0.0, 0.0, 1.0)
    if wp.dot(v, v) > SEGMENT_DEGENERATE_SQ:
        ax = wp.abs(v[0])
        ay = wp.abs(v[1])
        az = wp.abs(v[2])
        # cross with the axis least aligned with v, which is never (anti)parallel to it
        axis = wp.vec3(1.0, 0.0, 0.0)
        if ay <= ax and ay <= az:
            axis = wp.vec3(0.0, 1.0, 0.0)
        elif az <= ax and az <= ay:
            axis = wp.vec3(0.0, 0.0, 1.0)
        n = wp.normalize(wp.cross(v, axis))
    return n


@wp.func
def separation_normal(z: wp.vec3, d1: wp.vec3, d2: wp.vec3):
    """Unit normal z / |z| from segment 2 to segment 1; if the witness points coincide, normalize(d1 x d2),
    and if the segments are also parallel or points, any unit vector perpendicular to the longer one (spec s.4)."""
    n = wp.vec3(0.0, 0.0, 1.0)
    zl = wp.length(z)
    if zl > NORMAL_MIN_LENGTH:
        n = z / zl
    else:
        c = wp.cross(d1, d2)
        cc = wp.dot(c, c)
        if cc > PARALLEL_SIN_SQ * wp.dot(d1, d1) * wp.dot(d2, d2) and cc > 0.0:
            n = c / wp.sqrt(cc)
        elif wp.dot(d1, d1) >= wp.dot(d2, d2):
            n = any_perpendicular(d1)
        else:
            n = any_perpendicular(d2)
    return n


@wp.struct
class Capsule:
    """A capsule in the trunk frame with its end-point velocities and end-point Jacobians wrt one leg's joints.

    Jacobians are zero for capsules that do not move with the leg whose RMP is evaluated (neighbours, trunk);
    velocities may still be non-zero (a neighbour's own joint motion).
    """

    a: wp.vec3
    b: wp.vec3
    a_vel: wp.vec3
    b_vel: wp.vec3
    a_jac: wp.mat33
    b_jac: wp.mat33
    radius: float


@wp.func
def make_capsule(
    a: wp.vec3, b: wp.vec3, a_vel: wp.vec3, b_vel: wp.vec3, a_jac: wp.mat33, b_jac: wp.mat33, radius: float
):
    c = Capsule()
    c.a = a
    c.b = b
    c.a_vel = a_vel
    c.b_vel = b_vel
    c.a_jac = a_jac
    c.b_jac = b_jac
    c.radius = radius
    return c


@wp.func
def capsule_clearance(c1: Capsule, c2: Capsule):
    """Clearance task map between two capsules (spec s.4): (dist, dist_rate, jacobian_row).

    dist = |c1(s) - c2(t)| - r1 - r2 at the witness points; dist_rate = n . (v_c1 - v_c2);
    jacobian_row = (J_c1 - J_c2)^T n with s, t held fixed (exact: derivative of a minimum at the minimiser).
    """
    s, t = closest_points_segment_segment(c1.a, c1.b, c2.a, c2.b)
    w1 = c1.a + s * (c1.b - c1.a)
    w2 = c2.a + t * (c2.b - c2.a)
    n = separation_normal(w1 - w2, c1.b - c1.a, c2.b - c2.a)
    dist = wp.length(w1 - w2) - c1.radius - c2.radius
    v1 = (1.0 - s) * c1.a_vel + s * c1.b_vel
    v2 = (1.0 - t) * c2.a_vel + t * c2.b_vel
    j1 = (1.0 - s) * c1.a_jac + s * c1.b_jac
    j2 = (1.0 - t) * c2.a_jac + t * c2.b_jac
    jacobian_row = wp.transpose(j1 - j2) * n
    return dist, wp.dot(n, v1 - v2), jacobian_row
