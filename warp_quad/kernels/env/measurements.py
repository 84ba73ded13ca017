"""Per-world measurements of the simulated robot: centre of mass, ground contacts, divergence.

Contacts are measured kinematically against the flat ground plane z = 0: a shape touches the ground when its
lowest point is below `contact_height`. That is exact for our primitive shapes and needs no contact sensor.
"""

import warp as wp

GEO_SPHERE = wp.constant(3)
GEO_CAPSULE = wp.constant(4)
GEO_BOX = wp.constant(7)


@wp.func
def shape_lowest_z(X_ws: wp.transform, geo_type: int, scale: wp.vec3) -> float:
    """Height of the lowest point of a sphere, capsule (radius, half height along z) or box (half extents)."""
    p = wp.transform_get_translation(X_ws)
    q = wp.transform_get_rotation(X_ws)
    if geo_type == GEO_SPHERE:
        return p[2] - scale[0]
    if geo_type == GEO_CAPSULE:
        axis = wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))
        return p[2] - wp.abs(axis[2]) * scale[1] - scale[0]
    if geo_type == GEO_BOX:
        ex = wp.quat_rotate(q, wp.vec3(1.0, 0.0, 0.0))
        ey = wp.quat_rotate(q, wp.vec3(0.0, 1.0, 0.0))
        ez = wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))
        return p[2] - (wp.abs(ex[2]) * scale[0] + wp.abs(ey[2]) * scale[1] + wp.abs(ez[2]) * scale[2])
    return p[2]


@wp.func
def world_shape_lowest_z(
    world: int,
    local_shape: int,
    shapes_per_world: int,
    body_q: wp.array(dtype=wp.transform),
    shape_body: wp.array(dtype=int),
    shape_transform: wp.array(dtype=wp.transform),
    shape_type: wp.array(dtype=int),
    shape_scale: wp.array(dtype=wp.vec3),
) -> float:
    s = world * shapes_per_world + local_shape
    X_ws = wp.transform_multiply(body_q[shape_body[s]], shape_transform[s])
    return shape_lowest_z(X_ws, shape_type[s], shape_scale[s])


@wp.func
def is_finite_transform(X: wp.transform) -> bool:
    p = wp.transform_get_translation(X)
    q = wp.transform_get_rotation(X)
    return wp.isfinite(p) and wp.isfinite(q)


@wp.kernel
def measure_worlds(
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_mass: wp.array(dtype=float),
    body_com: wp.array(dtype=wp.vec3),
    bodies_per_world: int,
    shape_body: wp.array(dtype=int),
    shape_transform: wp.array(dtype=wp.transform),
    shape_type: wp.array(dtype=int),
    shape_scale: wp.array(dtype=wp.vec3),
    shapes_per_world: int,
    leg_shapes: wp.array2d(dtype=int),  # [4, 3] thigh, shank, foot (local shape index)
    trunk_shapes: wp.array(dtype=int),  # local shape indices of the trunk
    contact_height: float,
    max_speed: float,
    mask: wp.array(dtype=bool),  # measure only these worlds when only_masked
    only_masked: int,
    # outputs
    com: wp.array(dtype=wp.vec3),
    com_vel: wp.array(dtype=wp.vec3),
    foot_contact: wp.array2d(dtype=float),  # [N, 4] 0 / 1
    leg_contact: wp.array2d(dtype=float),  # [N, 4] any part of the leg on the ground
    trunk_lowest: wp.array(dtype=float),
    diverged: wp.array(dtype=bool),
):
    n = wp.tid()
    if only_masked != 0 and not mask[n]:
        return
    finite = bool(True)
    mass = float(0.0)
    moment = wp.vec3(0.0)
    momentum = wp.vec3(0.0)
    fastest = float(0.0)
    for k in range(bodies_per_world):
        b = n * bodies_per_world + k
        X = body_q[b]
        v = body_qd[b]
        lin = wp.spatial_top(v)
        ang = wp.spatial_bottom(v)
        if not (is_finite_transform(X) and wp.isfinite(lin) and wp.isfinite(ang)):
            finite = False
        m = body_mass[b]
        mass += m
        moment += m * wp.transform_point(X, body_com[b])
        momentum += m * lin
        fastest = wp.max(fastest, wp.max(wp.length(lin), wp.length(ang)))
    diverged[n] = (not finite) or fastest > max_speed
    if not finite:
        # keep downstream arithmetic finite; the world is reset this step
        com[n] = wp.vec3(0.0)
        com_vel[n] = wp.vec3(0.0)
        trunk_lowest[n] = 1.0
        for leg in range(4):
            foot_contact[n, leg] = 0.0
            leg_contact[n, leg] = 0.0
        return
    com[n] = moment / mass
    com_vel[n] = momentum / mass

    for leg in range(4):
        leg_low = float(1.0e6)
        for part in range(3):
            z = world_shape_lowest_z(n, leg_shapes[leg, part], shapes_per_world, body_q, shape_body, shape_transform, shape_type, shape_scale)
            leg_low = wp.min(leg_low, z)
            if part == 2:
                foot_contact[n, leg] = wp.where(z < contact_height, 1.0, 0.0)
        leg_contact[n, leg] = wp.where(leg_low < contact_height, 1.0, 0.0)

    low = float(1.0e6)
    for k in range(trunk_shapes.shape[0]):
        z = world_shape_lowest_z(n, trunk_shapes[k], shapes_per_world, body_q, shape_body, shape_transform, shape_type, shape_scale)
        low = wp.min(low, z)
    trunk_lowest[n] = low
