"""Thin batched kernels over the RMP building blocks, one thread per item (the public face is `warp_quad.rmp`)."""

import warp as wp

from warp_quad.kernels.rmp.leaves import CollisionLeafParams, TargetLeafParams, collision_rmp, target_rmp
from warp_quad.kernels.rmp.leg_kinematics import LegGeometry, foot_kinematics, leg_frames, shank_point, thigh_point
from warp_quad.kernels.rmp.rmpflow import pullback_vector, resolve_regularised
from warp_quad.kernels.rmp.segments import closest_points_segment_segment

wp.set_module_options({"enable_backward": False})


@wp.kernel
def target_rmp_kernel(
    x: wp.array(dtype=wp.vec3),
    xd: wp.array(dtype=wp.vec3),
    x0: wp.array(dtype=wp.vec3),
    params: TargetLeafParams,
    a_out: wp.array(dtype=wp.vec3),
    metric_out: wp.array(dtype=wp.mat33),
):
    i = wp.tid()
    a, metric = target_rmp(x[i], xd[i], x0[i], params)
    a_out[i] = a
    metric_out[i] = metric


@wp.kernel
def collision_rmp_kernel(
    dist: wp.array(dtype=float),
    dist_rate: wp.array(dtype=float),
    params: CollisionLeafParams,
    a_out: wp.array(dtype=float),
    metric_out: wp.array(dtype=float),
):
    i = wp.tid()
    a, m = collision_rmp(dist[i], dist_rate[i], params)
    a_out[i] = a
    metric_out[i] = m


@wp.kernel
def closest_points_kernel(
    p1: wp.array(dtype=wp.vec3),
    q1: wp.array(dtype=wp.vec3),
    p2: wp.array(dtype=wp.vec3),
    q2: wp.array(dtype=wp.vec3),
    s_out: wp.array(dtype=float),
    t_out: wp.array(dtype=float),
    dist_out: wp.array(dtype=float),
):
    i = wp.tid()
    a1 = p1[i]
    a2 = p2[i]
    s, t = closest_points_segment_segment(a1, q1[i], a2, q2[i])
    s_out[i] = s
    t_out[i] = t
    dist_out[i] = wp.length((a1 + s * (q1[i] - a1)) - (a2 + t * (q2[i] - a2)))


@wp.kernel
def pullback_kernel(
    jac: wp.array3d(dtype=float),
    jdot_qd: wp.array2d(dtype=float),
    a: wp.array2d(dtype=float),
    metric: wp.array3d(dtype=float),
    f_out: wp.array2d(dtype=float),
    metric_out: wp.array3d(dtype=float),
):
    """(B, k, n) Jacobians with k, n <= 3, zero-padded to 3x3 for the mat33 pullback."""
    b = wp.tid()
    k = jac.shape[1]
    n = jac.shape[2]
    J = wp.mat33(0.0)
    M = wp.mat33(0.0)
    jd = wp.vec3(0.0, 0.0, 0.0)
    av = wp.vec3(0.0, 0.0, 0.0)
    for r in range(k):
        jd[r] = jdot_qd[b, r]
        av[r] = a[b, r]
        for c in range(n):
            J[r, c] = jac[b, r, c]
        for c in range(k):
            M[r, c] = metric[b, r, c]
    f, M_root = pullback_vector(J, jd, av, M)
    for r in range(n):
        f_out[b, r] = f[r]
        for c in range(n):
            metric_out[b, r, c] = M_root[r, c]


@wp.kernel
def resolve_kernel(
    f: wp.array2d(dtype=float),
    metric: wp.array3d(dtype=float),
    reg: float,
    qdd_out: wp.array2d(dtype=float),
):
    """(B, n) with n <= 3; unused dimensions are padded with an identity block (decoupled, zero force)."""
    b = wp.tid()
    n = f.shape[1]
    M = wp.identity(n=3, dtype=float)
    fv = wp.vec3(0.0, 0.0, 0.0)
    for r in range(n):
        fv[r] = f[b, r]
        for c in range(n):
            M[r, c] = metric[b, r, c]
    qdd = resolve_regularised(fv, M, reg)
    for r in range(n):
        qdd_out[b, r] = qdd[r]


@wp.kernel
def leg_kinematics_kernel(
    q: wp.array2d(dtype=wp.vec3),
    qd: wp.array2d(dtype=wp.vec3),
    geom: LegGeometry,
    foot_out: wp.array2d(dtype=wp.vec3),
    foot_jac_out: wp.array2d(dtype=wp.mat33),
    foot_bias_out: wp.array2d(dtype=wp.vec3),
    hfe_out: wp.array2d(dtype=wp.vec3),
    kfe_out: wp.array2d(dtype=wp.vec3),
    thigh_a_out: wp.array2d(dtype=wp.vec3),
    thigh_a_jac_out: wp.array2d(dtype=wp.mat33),
    thigh_b_out: wp.array2d(dtype=wp.vec3),
    thigh_b_jac_out: wp.array2d(dtype=wp.mat33),
    shank_a_out: wp.array2d(dtype=wp.vec3),
    shank_a_jac_out: wp.array2d(dtype=wp.mat33),
    shank_b_out: wp.array2d(dtype=wp.vec3),
    shank_b_jac_out: wp.array2d(dtype=wp.mat33),
):
    world, leg = wp.tid()
    ql = q[world, leg]
    qdl = qd[world, leg]
    foot, foot_jac, foot_bias = foot_kinematics(geom, leg, ql, qdl)
    foot_out[world, leg] = foot
    foot_jac_out[world, leg] = foot_jac
    foot_bias_out[world, leg] = foot_bias
    fr = leg_frames(geom, leg, ql, qdl)
    hfe_out[world, leg] = fr.hfe_pos
    kfe_out[world, leg] = fr.kfe_pos
    p, jac, vel = thigh_point(fr, geom.thigh_a[leg])
    thigh_a_out[world, leg] = p
    thigh_a_jac_out[world, leg] = jac
    p, jac, vel = thigh_point(fr, geom.thigh_b[leg])
    thigh_b_out[world, leg] = p
    thigh_b_jac_out[world, leg] = jac
    p, jac, vel = shank_point(fr, geom.shank_a[leg])
    shank_a_out[world, leg] = p
    shank_a_jac_out[world, leg] = jac
    p, jac, vel = shank_point(fr, geom.shank_b[leg])
    shank_b_out[world, leg] = p
    shank_b_jac_out[world, leg] = jac
