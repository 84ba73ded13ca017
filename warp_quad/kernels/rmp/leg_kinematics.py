"""Per-leg forward kinematics in the trunk (base) frame, with Jacobians wrt (HAA, HFE, KFE).

Base-aligned body frames (docs/ROBOT.md, "Frames, legs and signs"): HAA about +x, HFE and KFE about +y, zero joint
rpy, so R_hip = Rx(q_haa), R_thigh = R_hip Ry(q_hfe), R_shank = R_hip Ry(q_hfe + q_kfe). The geometry (joint origins,
capsule end points, foot centre) comes in as `LegGeometry` arrays read from the asset, never as constants here.
"""

import warp as wp

from warp_quad.kernels.rmp.segments import Capsule, make_capsule

wp.set_module_options({"enable_backward": False})


@wp.struct
class LegGeometry:
    """Leg geometry per leg in LEGS order (arrays of 4) and the two trunk capsules (arrays of 2).

    Frames as in `warp_quad.env.robot.RobotGeometry`: HAA origin in the base frame, HFE origin in the hip frame,
    KFE origin and thigh capsule in the thigh frame, shank capsule and foot centre in the shank frame.
    """

    haa_origin: wp.array(dtype=wp.vec3)
    hfe_origin: wp.array(dtype=wp.vec3)
    kfe_origin: wp.array(dtype=wp.vec3)
    foot_center: wp.array(dtype=wp.vec3)
    thigh_a: wp.array(dtype=wp.vec3)
    thigh_b: wp.array(dtype=wp.vec3)
    thigh_radius: wp.array(dtype=float)
    shank_a: wp.array(dtype=wp.vec3)
    shank_b: wp.array(dtype=wp.vec3)
    shank_radius: wp.array(dtype=float)
    trunk_a: wp.array(dtype=wp.vec3)
    trunk_b: wp.array(dtype=wp.vec3)
    trunk_radius: wp.array(dtype=float)


@wp.struct
class LegFrames:
    """Joint origins, body rotations and body velocities / bias accelerations (at zero qdd) of one leg."""

    haa_pos: wp.vec3
    hfe_pos: wp.vec3
    kfe_pos: wp.vec3
    rot_thigh: wp.mat33
    rot_shank: wp.mat33
    axis_haa: wp.vec3  # +x
    axis_pitch: wp.vec3  # HFE and KFE axis, R_hip +y
    omega_hip: wp.vec3
    omega_thigh: wp.vec3
    omega_shank: wp.vec3
    hfe_vel: wp.vec3
    kfe_vel: wp.vec3
    hfe_acc: wp.vec3
    kfe_acc: wp.vec3
    alpha_thigh: wp.vec3
    alpha_shank: wp.vec3


@wp.func
def rot_x(angle: float):
    c = wp.cos(angle)
    s = wp.sin(angle)
    return wp.mat33(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)


@wp.func
def rot_y(angle: float):
    c = wp.cos(angle)
    s = wp.sin(angle)
    return wp.mat33(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)


@wp.func
def leg_frames(geom: LegGeometry, leg: int, q: wp.vec3, qd: wp.vec3):
    """Frames of leg `leg` at joint angles q, with velocities and zero-qdd accelerations for joint rates qd."""
    fr = LegFrames()
    rot_hip = rot_x(q[0])
    fr.rot_thigh = rot_hip * rot_y(q[1])
    fr.rot_shank = rot_hip * rot_y(q[1] + q[2])
    fr.axis_haa = wp.vec3(1.0, 0.0, 0.0)
    fr.axis_pitch = rot_hip * wp.vec3(0.0, 1.0, 0.0)
    fr.haa_pos = geom.haa_origin[leg]
    fr.hfe_pos = fr.haa_pos + rot_hip * geom.hfe_origin[leg]
    fr.kfe_pos = fr.hfe_pos + fr.rot_thigh * geom.kfe_origin[leg]

    # velocity recursion (HAA origin is fixed in the trunk)
    fr.omega_hip = qd[0] * fr.axis_haa
    fr.omega_thigh = fr.omega_hip + qd[1] * fr.axis_pitch
    fr.omega_shank = fr.omega_thigh + qd[2] * fr.axis_pitch
    r_hfe = fr.hfe_pos - fr.haa_pos
    r_kfe = fr.kfe_pos - fr.hfe_pos
    fr.hfe_vel = wp.cross(fr.omega_hip, r_hfe)
    fr.kfe_vel = fr.hfe_vel + wp.cross(fr.omega_thigh, r_kfe)

    # bias accelerations (qdd = 0): the pitch axis turns with the hip, d(axis_pitch)/dt = omega_hip x axis_pitch
    axis_pitch_rate = wp.cross(fr.omega_hip, fr.axis_pitch)
    fr.alpha_thigh = qd[1] * axis_pitch_rate
    fr.alpha_shank = (qd[1] + qd[2]) * axis_pitch_rate
    fr.hfe_acc = wp.cross(fr.omega_hip, fr.hfe_vel)
    fr.kfe_acc = fr.hfe_acc + wp.cross(fr.alpha_thigh, r_kfe) + wp.cross(fr.omega_thigh, fr.kfe_vel - fr.hfe_vel)
    return fr


@wp.func
def thigh_point(fr: LegFrames, local: wp.vec3):
    """(position, Jacobian, velocity) of a point fixed in the thigh frame."""
    p = fr.hfe_pos + fr.rot_thigh * local
    jac = wp.matrix_from_cols(
        wp.cross(fr.axis_haa, p - fr.haa_pos), wp.cross(fr.axis_pitch, p - fr.hfe_pos), wp.vec3(0.0, 0.0, 0.0)
    )
    vel = fr.hfe_vel + wp.cross(fr.omega_thigh, p - fr.hfe_pos)
    return p, jac, vel


@wp.func
def shank_point(fr: LegFrames, local: wp.vec3):
    """(position, Jacobian, velocity) of a point fixed in the shank frame."""
    p = fr.kfe_pos + fr.rot_shank * local
    jac = wp.matrix_from_cols(
        wp.cross(fr.axis_haa, p - fr.haa_pos),
        wp.cross(fr.axis_pitch, p - fr.hfe_pos),
        wp.cross(fr.axis_pitch, p - fr.kfe_pos),
    )
    vel = fr.kfe_vel + wp.cross(fr.omega_shank, p - fr.kfe_pos)
    return p, jac, vel


@wp.func
def shank_point_bias_acceleration(fr: LegFrames, p: wp.vec3, vel: wp.vec3):
    """Jdot qd of a shank point p with velocity vel: its acceleration at zero joint acceleration."""
    r = p - fr.kfe_pos
    return fr.kfe_acc + wp.cross(fr.alpha_shank, r) + wp.cross(fr.omega_shank, vel - fr.kfe_vel)


@wp.func
def foot_kinematics(geom: LegGeometry, leg: int, q: wp.vec3, qd: wp.vec3):
    """Foot-sphere centre: (position, Jacobian, Jdot qd) in the trunk frame."""
    fr = leg_frames(geom, leg, q, qd)
    p, jac, vel = shank_point(fr, geom.foot_center[leg])
    return p, jac, shank_point_bias_acceleration(fr, p, vel)


@wp.func
def leg_capsules(geom: LegGeometry, leg: int, q: wp.vec3, qd: wp.vec3):
    """Thigh and shank capsules of leg `leg` in the trunk frame, with end-point velocities and Jacobians."""
    fr = leg_frames(geom, leg, q, qd)
    ta, ta_jac, ta_vel = thigh_point(fr, geom.thigh_a[leg])
    tb, tb_jac, tb_vel = thigh_point(fr, geom.thigh_b[leg])
    sa, sa_jac, sa_vel = shank_point(fr, geom.shank_a[leg])
    sb, sb_jac, sb_vel = shank_point(fr, geom.shank_b[leg])
    thigh = make_capsule(ta, tb, ta_vel, tb_vel, ta_jac, tb_jac, geom.thigh_radius[leg])
    shank = make_capsule(sa, sb, sa_vel, sb_vel, sa_jac, sb_jac, geom.shank_radius[leg])
    return thigh, shank


@wp.func
def trunk_capsule(geom: LegGeometry, index: int):
    """Trunk capsule `index` (fixed in the trunk frame: zero velocity and Jacobian)."""
    zero = wp.vec3(0.0, 0.0, 0.0)
    return make_capsule(
        geom.trunk_a[index], geom.trunk_b[index], zero, zero, wp.mat33(0.0), wp.mat33(0.0), geom.trunk_radius[index]
    )


@wp.func
def without_jacobian(c: Capsule):
    """The same capsule seen from another leg's joints: velocities kept, Jacobians zero."""
    return make_capsule(c.a, c.b, c.a_vel, c.b_vel, wp.mat33(0.0), wp.mat33(0.0), c.radius)
