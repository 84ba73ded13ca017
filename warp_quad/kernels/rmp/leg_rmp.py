"""The composite leg RMP: for every world and leg, the chosen leaf RMP(s), pulled back to the leg's 3 joints,
resolved to a joint acceleration and turned into the joint-target correction of docs/RMP.md ("On a leg").

Task maps (trunk frame, docs/RMP.md "On a leg"):
- target RMP: x = com_trunk - foot(q), J = -J_foot(q) (the foot is held; com_trunk is an input, not a function of
  this leg's q), x0 = com_target_trunk - foot(q), xd = J qd, curvature Jdot qd = -(foot bias acceleration), analytic.
- collision RMPs, summed: clearances of this leg's thigh and shank capsules to the thigh and shank capsules of the
  lateral neighbour (LF-RF, LH-RH) and of the fore/aft neighbour on the same side (LF-LH, RF-RH), and of this leg's
  shank to both trunk capsules (thigh-trunk is skipped: the thigh sits beside the trunk by design, as MuJoCo
  Menagerie excludes base-thigh contacts). The clearance rate includes the neighbour's own joint motion; the
  Jacobian is wrt this leg's joints only. Curvature Jdot qd: central difference of the clearance rate along the
  joint motion (this leg and the neighbour each move along their own qd for +-tau seconds), with the witness points
  re-solved at each perturbed configuration (spec s.4).
"""

import warp as wp

from warp_quad.kernels.conventions import RMP_CHOICES
from warp_quad.kernels.rmp.leaves import CollisionLeafParams, TargetLeafParams, collision_rmp, target_rmp
from warp_quad.kernels.rmp.leg_kinematics import (
    LegGeometry,
    foot_kinematics,
    leg_capsules,
    trunk_capsule,
    without_jacobian,
)
from warp_quad.kernels.rmp.rmpflow import pullback_scalar, pullback_vector, resolve_regularised
from warp_quad.kernels.rmp.segments import Capsule, capsule_clearance

wp.set_module_options({"enable_backward": False})

CHOICE_TARGET = wp.constant(RMP_CHOICES.index("target"))
CHOICE_COLLISION = wp.constant(RMP_CHOICES.index("collision"))


@wp.struct
class LegRMPSettings:
    blend: int  # 1: both leaves summed by their metrics (RMPflow); 0: the leaf picked by `choice`
    resolve_reg: float  # lambda of qdd = (M + lambda I)^-1 f
    dt: float  # control period [s]
    correction_scale: float
    correction_clip: float  # [rad], per joint
    curvature_fd_step: float  # joint-space step [rad] of the collision curvature central difference


@wp.func
def lateral_leg(leg: int):
    """LF <-> RF, LH <-> RH (LEGS = LF, RF, LH, RH)."""
    return leg + 1 - 2 * (leg % 2)


@wp.func
def fore_aft_leg(leg: int):
    """LF <-> LH, RF <-> RH."""
    return (leg + 2) % 4


@wp.func
def max_abs(v: wp.vec3):
    return wp.max(wp.max(wp.abs(v[0]), wp.abs(v[1])), wp.abs(v[2]))


@wp.func
def target_leaf_pullback(
    geom: LegGeometry, leg: int, q: wp.vec3, qd: wp.vec3, com: wp.vec3, com_target: wp.vec3, p: TargetLeafParams
):
    foot, foot_jac, foot_bias = foot_kinematics(geom, leg, q, qd)
    jac = -foot_jac
    a, metric = target_rmp(com - foot, jac * qd, com_target - foot, p)
    return pullback_vector(jac, -foot_bias, a, metric)


@wp.func
def collision_pair_pullback(
    mine_minus: Capsule,
    mine: Capsule,
    mine_plus: Capsule,
    other_minus: Capsule,
    other: Capsule,
    other_plus: Capsule,
    tau: float,
    p: CollisionLeafParams,
):
    dist, rate, jac_row = capsule_clearance(mine, other)
    dist_minus, rate_minus, row_minus = capsule_clearance(mine_minus, other_minus)
    dist_plus, rate_plus, row_plus = capsule_clearance(mine_plus, other_plus)
    jdot_qd = (rate_plus - rate_minus) / (2.0 * tau)
    a, m = collision_rmp(dist, rate, p)
    return pullback_scalar(jac_row, jdot_qd, a, m)


@wp.func
def capsule_versus_leg(
    mine_minus: Capsule,
    mine: Capsule,
    mine_plus: Capsule,
    thigh_minus: Capsule,
    thigh: Capsule,
    thigh_plus: Capsule,
    shank_minus: Capsule,
    shank: Capsule,
    shank_plus: Capsule,
    tau: float,
    p: CollisionLeafParams,
):
    f1, m1 = collision_pair_pullback(mine_minus, mine, mine_plus, thigh_minus, thigh, thigh_plus, tau, p)
    f2, m2 = collision_pair_pullback(mine_minus, mine, mine_plus, shank_minus, shank, shank_plus, tau, p)
    return f1 + f2, m1 + m2


@wp.func
def collision_leaves_pullback(
    geom: LegGeometry,
    leg: int,
    q: wp.vec3,
    qd: wp.vec3,
    lat: int,
    q_lat: wp.vec3,
    qd_lat: wp.vec3,
    fa: int,
    q_fa: wp.vec3,
    qd_fa: wp.vec3,
    p: CollisionLeafParams,
    fd_step: float,
):
    # one time step for all three legs, so that each pair moves consistently; |dq| <= fd_step per joint
    vmax = wp.max(wp.max(max_abs(qd), max_abs(qd_lat)), max_abs(qd_fa))
    tau = fd_step / wp.max(vmax, 1.0)

    th_m, sh_m = leg_capsules(geom, leg, q - tau * qd, qd)
    th, sh = leg_capsules(geom, leg, q, qd)
    th_p, sh_p = leg_capsules(geom, leg, q + tau * qd, qd)

    lth_m, lsh_m = leg_capsules(geom, lat, q_lat - tau * qd_lat, qd_lat)
    lth, lsh = leg_capsules(geom, lat, q_lat, qd_lat)
    lth_p, lsh_p = leg_capsules(geom, lat, q_lat + tau * qd_lat, qd_lat)
    lth_m = without_jacobian(lth_m)
    lth = without_jacobian(lth)
    lth_p = without_jacobian(lth_p)
    lsh_m = without_jacobian(lsh_m)
    lsh = without_jacobian(lsh)
    lsh_p = without_jacobian(lsh_p)

    fth_m, fsh_m = leg_capsules(geom, fa, q_fa - tau * qd_fa, qd_fa)
    fth, fsh = leg_capsules(geom, fa, q_fa, qd_fa)
    fth_p, fsh_p = leg_capsules(geom, fa, q_fa + tau * qd_fa, qd_fa)
    fth_m = without_jacobian(fth_m)
    fth = without_jacobian(fth)
    fth_p = without_jacobian(fth_p)
    fsh_m = without_jacobian(fsh_m)
    fsh = without_jacobian(fsh)
    fsh_p = without_jacobian(fsh_p)

    f, metric = capsule_versus_leg(th_m, th, th_p, lth_m, lth, lth_p, lsh_m, lsh, lsh_p, tau, p)
    f1, m1 = capsule_versus_leg(th_m, th, th_p, fth_m, fth, fth_p, fsh_m, fsh, fsh_p, tau, p)
    f2, m2 = capsule_versus_leg(sh_m, sh, sh_p, lth_m, lth, lth_p, lsh_m, lsh, lsh_p, tau, p)
    f3, m3 = capsule_versus_leg(sh_m, sh, sh_p, fth_m, fth, fth_p, fsh_m, fsh, fsh_p, tau, p)
    trunk0 = trunk_capsule(geom, 0)
    trunk1 = trunk_capsule(geom, 1)
    f4, m4 = collision_pair_pullback(sh_m, sh, sh_p, trunk0, trunk0, trunk0, tau, p)
    f5, m5 = collision_pair_pullback(sh_m, sh, sh_p, trunk1, trunk1, trunk1, tau, p)
    return f + f1 + f2 + f3 + f4 + f5, metric + m1 + m2 + m3 + m4 + m5


@wp.func
def joint_target_correction(qd: wp.vec3, qdd: wp.vec3, s: LegRMPSettings):
    """dq = scale * clip(qd dt + qdd dt^2 / 2, -clip, clip) per joint (docs/RMP.md, "On a leg")."""
    step = qd * s.dt + 0.5 * s.dt * s.dt * qdd
    c = s.correction_clip
    clipped = wp.vec3(wp.clamp(step[0], -c, c), wp.clamp(step[1], -c, c), wp.clamp(step[2], -c, c))
    return s.correction_scale * clipped


@wp.kernel
def leg_rmp_kernel(
    q: wp.array2d(dtype=wp.vec3),
    qd: wp.array2d(dtype=wp.vec3),
    com_trunk: wp.array(dtype=wp.vec3),
    com_target_trunk: wp.array(dtype=wp.vec3),
    choice: wp.array2d(dtype=wp.int32),
    geom: LegGeometry,
    target_params: TargetLeafParams,
    collision_params: CollisionLeafParams,
    settings: LegRMPSettings,
    dq_out: wp.array2d(dtype=wp.vec3),
    qdd_out: wp.array2d(dtype=wp.vec3),
):
    """One thread per (world, leg). choice 0: target RMP, 1: collision RMPs, other values: no RMP (qdd = 0);
    settings.blend != 0 ignores choice and sums both. qdd_out may have zero rows (not written)."""
    world, leg = wp.tid()
    q_leg = q[world, leg]
    qd_leg = qd[world, leg]
    k = choice[world, leg]
    use_target = settings.blend != 0 or k == CHOICE_TARGET
    use_collision = settings.blend != 0 or k == CHOICE_COLLISION

    f = wp.vec3(0.0, 0.0, 0.0)
    metric = wp.mat33(0.0)
    if use_target:
        ft, mt = target_leaf_pullback(
            geom, leg, q_leg, qd_leg, com_trunk[world], com_target_trunk[world], target_params
        )
        f = f + ft
        metric = metric + mt
    if use_collision:
        lat = lateral_leg(leg)
        fa = fore_aft_leg(leg)
        fc, mc = collision_leaves_pullback(
            geom,
            leg,
            q_leg,
            qd_leg,
            lat,
            q[world, lat],
            qd[world, lat],
            fa,
            q[world, fa],
            qd[world, fa],
            collision_params,
            settings.curvature_fd_step,
        )
        f = f + fc
        metric = metric + mc

    qdd = resolve_regularised(f, metric, settings.resolve_reg)
    dq_out[world, leg] = joint_target_correction(qd_leg, qdd, settings)
    if qdd_out.shape[0] > 0:
        qdd_out[world, leg] = qdd
