"""Plain batched torch implementation of the RMP maths of `warp_quad.rmp` (docs/RMP.md).

Used by the tests (as the independent second implementation, in float32 and float64) and by the benchmark (as
the torch baseline doing the same work). Vectorised over the batch with `torch.where` for the branches; no
Python loops over items. Parameters are the dataclasses of `warp_quad.rmp` (read by attribute).
"""

from __future__ import annotations

import torch

SEGMENT_DEGENERATE_SQ = 1.0e-12
PARALLEL_SIN_SQ = 1.0e-12
NORMAL_MIN_LENGTH = 1.0e-6
PIVOT_REL_FLOOR = 1.0e-7

LATERAL_LEG = (1, 0, 3, 2)  # LF<->RF, LH<->RH in LEGS = (LF, RF, LH, RH)
FORE_AFT_LEG = (2, 3, 0, 1)  # LF<->LH, RF<->RH


def _dot(u, v):
    return (u * v).sum(-1)


def _safe(den):
    """den where it is non-zero, else 1 (the result is discarded by a torch.where)."""
    return torch.where(den != 0, den, torch.ones_like(den))


# ---------------------------------------------------------------------------------------------------------------
# leaves


def target_rmp(x, xd, x0, p):
    """(a, M) of the target RMP, x, xd, x0 (..., 3)."""
    d = x0 - x
    rho = torch.linalg.vector_norm(d, dim=-1, keepdim=True)
    a = p.accel_p_gain * d / (rho + p.accel_norm_eps)
    if p.damping == "quadratic":
        a = a - p.accel_d_gain * torch.linalg.vector_norm(xd, dim=-1, keepdim=True) * xd
    else:
        a = a - p.accel_d_gain * xd
    n = d / torch.clamp(rho, min=0.1 * p.accel_norm_eps)
    rho_sq = rho[..., None] ** 2
    alpha = (1 - p.min_metric_alpha) * torch.exp(-rho_sq / (2 * p.metric_alpha_length_scale**2)) + p.min_metric_alpha
    beta = torch.exp(-rho_sq / (2 * p.proximity_metric_boost_length_scale**2))
    boost = beta * p.proximity_metric_boost_scalar + (1 - beta)
    eye = torch.eye(3, dtype=x.dtype, device=x.device)
    outer = n[..., :, None] * n[..., None, :]
    metric = boost * (alpha * p.max_metric_scalar * eye + (1 - alpha) * p.min_metric_scalar * outer)
    return a, metric


def collision_rmp(dist, dist_rate, p):
    """(a, m) of the collision RMP on x = max(dist - margin, 0) and its rate."""
    x = torch.clamp(dist - p.margin, min=0.0)
    xd = dist_rate
    gate = torch.sigmoid(-xd / p.damping_velocity_gate_length_scale)
    r = p.metric_modulation_radius
    g = torch.where(x <= r, (1 - x / r) ** 2, torch.zeros_like(x))
    a = p.repulsion_gain * torch.exp(-x / p.repulsion_std_dev) - p.damping_gain * gate * xd / (
        x / p.damping_std_dev + p.damping_robustness_eps
    )
    m = gate * g * p.metric_scalar / (x / p.metric_exploder_std_dev + p.metric_exploder_eps)
    return a, m


# ---------------------------------------------------------------------------------------------------------------
# segments


def closest_points(p1, q1, p2, q2):
    """(s, t) of the closest points of two segments (Ericson 5.1.9, same branches as the Warp func)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = _dot(d1, d1), _dot(d2, d2), _dot(d2, r)
    c, b = _dot(d1, r), _dot(d1, d2)
    zero = torch.zeros_like(a)
    point1, point2 = a <= SEGMENT_DEGENERATE_SQ, e <= SEGMENT_DEGENERATE_SQ

    n = torch.linalg.cross(d1, d2)
    denom = _dot(n, n)  # = a e - b^2, without its float32 cancellation
    numer = _dot(n, torch.linalg.cross(d2, r))  # = b f - c e
    s = torch.where(denom > PARALLEL_SIN_SQ * a * e, torch.clamp(numer / _safe(denom), 0, 1), zero)
    t = (b * s + f) / _safe(e)
    s = torch.where(
        t < 0, torch.clamp(-c / _safe(a), 0, 1), torch.where(t > 1, torch.clamp((b - c) / _safe(a), 0, 1), s)
    )
    t = torch.clamp(t, 0, 1)

    # one or both segments are points
    s = torch.where(point2, torch.clamp(-c / _safe(a), 0, 1), s)
    t = torch.where(point2, zero, t)
    t = torch.where(point1, torch.where(point2, zero, torch.clamp(f / _safe(e), 0, 1)), t)
    s = torch.where(point1, zero, s)
    return s, t


def _any_perpendicular(v):
    av = v.abs()
    ax, ay, az = av[..., 0], av[..., 1], av[..., 2]
    eye = torch.eye(3, dtype=v.dtype, device=v.device)
    axis = torch.where(
        ((ay <= ax) & (ay <= az))[..., None],
        eye[1].expand_as(v),
        torch.where(((az <= ax) & (az <= ay))[..., None], eye[2].expand_as(v), eye[0].expand_as(v)),
    )
    c = torch.linalg.cross(v, axis)
    n = c / _safe(torch.linalg.vector_norm(c, dim=-1, keepdim=True))
    return torch.where((_dot(v, v) > SEGMENT_DEGENERATE_SQ)[..., None], n, eye[2].expand_as(v))


def separation_normal(z, d1, d2):
    zl = torch.linalg.vector_norm(z, dim=-1, keepdim=True)
    c = torch.linalg.cross(d1, d2)
    cc = _dot(c, c)
    use_cross = (cc > PARALLEL_SIN_SQ * _dot(d1, d1) * _dot(d2, d2)) & (cc > 0)
    fallback = torch.where(
        use_cross[..., None],
        c / _safe(torch.sqrt(cc))[..., None],
        torch.where((_dot(d1, d1) >= _dot(d2, d2))[..., None], _any_perpendicular(d1), _any_perpendicular(d2)),
    )
    return torch.where(zl > NORMAL_MIN_LENGTH, z / _safe(zl), fallback)


def capsule_clearance(c1: dict, c2: dict):
    """(dist, dist_rate, jacobian_row) between capsules given as dicts of a, b, a_vel, b_vel, a_jac, b_jac, radius."""
    s, t = closest_points(c1["a"], c1["b"], c2["a"], c2["b"])
    s1, t1 = s[..., None], t[..., None]
    w1 = c1["a"] + s1 * (c1["b"] - c1["a"])
    w2 = c2["a"] + t1 * (c2["b"] - c2["a"])
    n = separation_normal(w1 - w2, c1["b"] - c1["a"], c2["b"] - c2["a"])
    dist = torch.linalg.vector_norm(w1 - w2, dim=-1) - c1["radius"] - c2["radius"]
    v1 = (1 - s1) * c1["a_vel"] + s1 * c1["b_vel"]
    v2 = (1 - t1) * c2["a_vel"] + t1 * c2["b_vel"]
    rate = _dot(n, v1 - v2)
    row = None
    if "a_jac" in c1:
        j1 = (1 - s1[..., None]) * c1["a_jac"] + s1[..., None] * c1["b_jac"]
        row = torch.einsum("...rc,...r->...c", j1, n)
        if "a_jac" in c2:
            j2 = (1 - t1[..., None]) * c2["a_jac"] + t1[..., None] * c2["b_jac"]
            row = row - torch.einsum("...rc,...r->...c", j2, n)
    return dist, rate, row


# ---------------------------------------------------------------------------------------------------------------
# RMPflow algebra


def pullback(J, jdot_qd, a, M):
    """f = J^T M (a - Jdot qd), M_root = J^T M J for J (..., k, n)."""
    f = torch.einsum("...kn,...kl,...l->...n", J, M, a - jdot_qd)
    M_root = torch.einsum("...kn,...kl,...lm->...nm", J, M, J)
    return f, M_root


def resolve(f, M, reg):
    """qdd = (M + reg I)^-1 f."""
    n = f.shape[-1]
    A = M + reg * torch.eye(n, dtype=M.dtype, device=M.device)
    return torch.linalg.solve(A, f.unsqueeze(-1)).squeeze(-1)


def resolve_cholesky(f, M, reg):
    """The Warp resolve step by step (3x3 Cholesky with floored pivots): finite for singular M, used by the
    composite so that both implementations agree also where M + reg I is numerically singular."""
    a00, a11, a22 = M[..., 0, 0] + reg, M[..., 1, 1] + reg, M[..., 2, 2] + reg
    floor = PIVOT_REL_FLOOR * torch.maximum(torch.maximum(a00.abs(), a11.abs()), a22.abs()) + 1e-30
    l00 = torch.sqrt(torch.maximum(a00, floor))
    l10 = M[..., 1, 0] / l00
    l20 = M[..., 2, 0] / l00
    l11 = torch.sqrt(torch.maximum(a11 - l10 * l10, floor))
    l21 = (M[..., 2, 1] - l20 * l10) / l11
    l22 = torch.sqrt(torch.maximum(a22 - l20 * l20 - l21 * l21, floor))
    y0 = f[..., 0] / l00
    y1 = (f[..., 1] - l10 * y0) / l11
    y2 = (f[..., 2] - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return torch.stack((x0, x1, x2), dim=-1)


# ---------------------------------------------------------------------------------------------------------------
# leg kinematics


def anymal_c_geometry() -> dict:
    """ANYmal C leg geometry from the mirror tables of docs/ROBOT.md ("Joints", "Collision shapes").

    numpy float32 in the field layout of `warp_quad.env.robot.RobotGeometry`. For tests and benchmarks that need no
    Newton model; a test checks it against the geometry read from assets/anymal_c.xml."""
    import numpy as np

    sx = np.array([1.0, 1.0, -1.0, -1.0])[:, None]  # LF, RF, LH, RH
    sy = np.array([1.0, -1.0, 1.0, -1.0])[:, None]

    def mirrored(x, y, z):
        return (np.array([x, y, z]) * np.hstack((sx, sy, np.ones_like(sx)))).astype(np.float32)

    four = lambda v: np.full(4, v, dtype=np.float32)  # noqa: E731
    return {
        "haa_origin": mirrored(0.2999, 0.104, 0.0),
        "hfe_origin": mirrored(0.0599, 0.08381, 0.0),
        "kfe_origin": mirrored(0.0, 0.1003, -0.285),
        "foot_center": mirrored(0.08795, 0.01305, -0.31547),
        "foot_radius": four(0.03),
        "thigh_a": mirrored(0.0, 0.03, 0.0),
        "thigh_b": mirrored(0.0, 0.03, -0.285),
        "thigh_radius": four(0.04),
        "shank_a": mirrored(0.0, 0.013, 0.0),
        "shank_b": mirrored(0.08795, 0.01305, -0.31547),
        "shank_radius": four(0.02),
        "trunk_a": np.array([[-0.4345, 0.07, 0.0], [-0.4345, -0.07, 0.0]], dtype=np.float32),
        "trunk_b": np.array([[0.4345, 0.07, 0.0], [0.4345, -0.07, 0.0]], dtype=np.float32),
        "trunk_radius": np.full(2, 0.09, dtype=np.float32),
    }


def geometry_tensors(arrays: dict, dtype=torch.float32, device="cpu") -> dict:
    """torch tensors of a geometry dict (as from `warp_quad.rmp.geometry_arrays`)."""
    return {k: torch.as_tensor(v, dtype=dtype, device=device) for k, v in arrays.items()}


def _rot_x(angle):
    c, s = torch.cos(angle), torch.sin(angle)
    o, z = torch.ones_like(c), torch.zeros_like(c)
    return torch.stack((o, z, z, z, c, -s, z, s, c), dim=-1).reshape(*angle.shape, 3, 3)


def _rot_y(angle):
    c, s = torch.cos(angle), torch.sin(angle)
    o, z = torch.ones_like(c), torch.zeros_like(c)
    return torch.stack((c, z, s, z, o, z, -s, z, c), dim=-1).reshape(*angle.shape, 3, 3)


def _mv(R, v):
    return torch.einsum("...ij,...j->...i", R, v)


def leg_kinematics(q, qd, geom: dict) -> dict:
    """FK of all legs, q and qd (N, 4, 3): joint origins, points of the thigh/shank/foot with Jacobians (N, 4, 3, 3)
    and velocities, and the foot's bias acceleration Jdot qd. Same recursion as `kernels.leg_kinematics`."""
    cross = torch.linalg.cross
    rot_hip = _rot_x(q[..., 0])
    rot_thigh = rot_hip @ _rot_y(q[..., 1])
    rot_shank = rot_hip @ _rot_y(q[..., 1] + q[..., 2])
    axis_haa = torch.zeros_like(q)
    axis_haa[..., 0] = 1.0
    axis_pitch = rot_hip[..., :, 1]
    haa = geom["haa_origin"].expand_as(q)
    hfe = haa + _mv(rot_hip, geom["hfe_origin"].expand_as(q))
    kfe = hfe + _mv(rot_thigh, geom["kfe_origin"].expand_as(q))

    qd0, qd1, qd2 = qd[..., 0:1], qd[..., 1:2], qd[..., 2:3]
    omega_hip = qd0 * axis_haa
    omega_thigh = omega_hip + qd1 * axis_pitch
    omega_shank = omega_thigh + qd2 * axis_pitch
    hfe_vel = cross(omega_hip, hfe - haa)
    kfe_vel = hfe_vel + cross(omega_thigh, kfe - hfe)
    pitch_rate = cross(omega_hip, axis_pitch)
    alpha_thigh = qd1 * pitch_rate
    alpha_shank = (qd1 + qd2) * pitch_rate
    hfe_acc = cross(omega_hip, hfe_vel)
    kfe_acc = hfe_acc + cross(alpha_thigh, kfe - hfe) + cross(omega_thigh, kfe_vel - hfe_vel)

    def thigh_point(local):
        p = hfe + _mv(rot_thigh, local.expand_as(q))
        jac = torch.stack((cross(axis_haa, p - haa), cross(axis_pitch, p - hfe), torch.zeros_like(p)), dim=-1)
        return p, jac, hfe_vel + cross(omega_thigh, p - hfe)

    def shank_point(local):
        p = kfe + _mv(rot_shank, local.expand_as(q))
        jac = torch.stack((cross(axis_haa, p - haa), cross(axis_pitch, p - hfe), cross(axis_pitch, p - kfe)), dim=-1)
        return p, jac, kfe_vel + cross(omega_shank, p - kfe)

    out = {"hfe_position": hfe, "kfe_position": kfe}
    foot, foot_jac, foot_vel = shank_point(geom["foot_center"])
    out["foot"], out["foot_jacobian"], out["foot_velocity"] = foot, foot_jac, foot_vel
    out["foot_bias_acceleration"] = kfe_acc + cross(alpha_shank, foot - kfe) + cross(omega_shank, foot_vel - kfe_vel)
    for name, point in (
        ("thigh_a", thigh_point),
        ("thigh_b", thigh_point),
        ("shank_a", shank_point),
        ("shank_b", shank_point),
    ):
        p, jac, vel = point(geom[name])
        out[name], out[name + "_jacobian"], out[name + "_velocity"] = p, jac, vel
    return out


def _leg_capsules(kin: dict, geom: dict, with_jacobian: bool):
    caps = []
    for part in ("thigh", "shank"):
        c = {
            "a": kin[part + "_a"],
            "b": kin[part + "_b"],
            "a_vel": kin[part + "_a_velocity"],
            "b_vel": kin[part + "_b_velocity"],
            "radius": geom[part + "_radius"],
        }
        if with_jacobian:
            c["a_jac"], c["b_jac"] = kin[part + "_a_jacobian"], kin[part + "_b_jacobian"]
        caps.append(c)
    return caps


# ---------------------------------------------------------------------------------------------------------------
# composite


def collision_leaves_pullback(q, qd, geom, params, fd_step):
    """Sum over the collision leaves of every leg (N, 4): (f (N, 4, 3), M (N, 4, 3, 3)); see kernels/rmp/leg_rmp.py."""
    lat = torch.tensor(LATERAL_LEG, device=q.device)
    fa = torch.tensor(FORE_AFT_LEG, device=q.device)
    vmax_leg = qd.abs().amax(dim=-1)  # (N, 4)
    vmax = torch.maximum(torch.maximum(vmax_leg, vmax_leg[:, lat]), vmax_leg[:, fa])
    tau = fd_step / torch.clamp(vmax, min=1.0)  # (N, 4): per evaluated leg

    def capsules_at(sign):
        # this leg at q + sign tau qd, and each neighbour moved over the same tau (the evaluated leg's tau)
        mine = _leg_capsules(leg_kinematics(q + sign * tau[..., None] * qd, qd, geom), geom, True)
        q_lat, qd_lat = q[:, lat], qd[:, lat]
        q_fa, qd_fa = q[:, fa], qd[:, fa]
        geom_lat = {k: (v[lat] if v.shape[0] == 4 else v) for k, v in geom.items()}
        geom_fa = {k: (v[fa] if v.shape[0] == 4 else v) for k, v in geom.items()}
        lat_caps = _leg_capsules(
            leg_kinematics(q_lat + sign * tau[..., None] * qd_lat, qd_lat, geom_lat), geom_lat, False
        )
        fa_caps = _leg_capsules(leg_kinematics(q_fa + sign * tau[..., None] * qd_fa, qd_fa, geom_fa), geom_fa, False)
        return mine, lat_caps, fa_caps

    configs = [capsules_at(s) for s in (-1.0, 0.0, 1.0)]
    N = q.shape[0]
    zero3 = torch.zeros_like(q)
    trunk = [
        {
            "a": geom["trunk_a"][j].expand_as(q),
            "b": geom["trunk_b"][j].expand_as(q),
            "a_vel": zero3,
            "b_vel": zero3,
            "radius": geom["trunk_radius"][j],
        }
        for j in range(2)
    ]
    pairs = []  # (mine index, other getter)
    for mine_part in (0, 1):  # thigh, shank
        for group in (1, 2):  # lateral, fore/aft neighbour
            for other_part in (0, 1):
                pairs.append((mine_part, lambda cfg, g=group, o=other_part: cfg[g][o]))
    for j in range(2):
        pairs.append((1, lambda cfg, j=j: trunk[j]))

    f = torch.zeros(N, 4, 3, dtype=q.dtype, device=q.device)
    M = torch.zeros(N, 4, 3, 3, dtype=q.dtype, device=q.device)
    for mine_part, other in pairs:
        dist, rate, row = capsule_clearance(configs[1][0][mine_part], other(configs[1]))
        _, rate_minus, _ = capsule_clearance(configs[0][0][mine_part], other(configs[0]))
        _, rate_plus, _ = capsule_clearance(configs[2][0][mine_part], other(configs[2]))
        jdot_qd = (rate_plus - rate_minus) / (2 * tau)
        a, m = collision_rmp(dist, rate, params)
        f = f + row * (m * (a - jdot_qd))[..., None]
        M = M + m[..., None, None] * row[..., :, None] * row[..., None, :]
    return f, M


def target_leaf_pullback(q, qd, com, com_target, geom, params):
    kin = leg_kinematics(q, qd, geom)
    foot = kin["foot"]
    jac = -kin["foot_jacobian"]
    x = com[:, None, :] - foot
    x0 = com_target[:, None, :] - foot
    xd = torch.einsum("...ij,...j->...i", jac, qd)
    a, metric = target_rmp(x, xd, x0, params)
    return pullback(jac, -kin["foot_bias_acceleration"], a, metric)


def leg_rmp(
    q,
    qd,
    com_trunk,
    com_target_trunk,
    choice,
    geom,
    *,
    dt,
    target_params,
    collision_params,
    reg,
    curvature_fd_step,
    blend=False,
    correction_scale=1.0,
    correction_clip=0.5,
):
    """Reference of `warp_quad.rmp.leg_rmp`: (dq, qdd), both (N, 4, 3). Evaluates both leaves for every leg and
    masks by choice (the batched-torch way). reg and curvature_fd_step have no defaults here so that callers pass
    the library's (rmp.DEFAULT_RESOLVE_REG, rmp.DEFAULT_CURVATURE_FD_STEP)."""
    ft, mt = target_leaf_pullback(q, qd, com_trunk, com_target_trunk, geom, target_params)
    fc, mc = collision_leaves_pullback(q, qd, geom, collision_params, curvature_fd_step)
    use_t = torch.ones_like(choice, dtype=torch.bool) if blend else choice == 0
    use_c = torch.ones_like(choice, dtype=torch.bool) if blend else choice == 1
    f = torch.where(use_t[..., None], ft, 0) + torch.where(use_c[..., None], fc, 0)
    M = torch.where(use_t[..., None, None], mt, 0) + torch.where(use_c[..., None, None], mc, 0)
    qdd = resolve_cholesky(f, M, reg)
    dq = correction_scale * torch.clamp(qd * dt + 0.5 * dt * dt * qdd, -correction_clip, correction_clip)
    return dq, qdd
