"""Leaf RMPs as `@wp.func`s: the target RMP and the collision-avoidance RMP (docs/RMP.md, "The maths").

Parameter structs mirror the dataclasses of `warp_quad.rmp` (which documents the defaults).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.struct
class TargetLeafParams:
    accel_p_gain: float
    accel_d_gain: float
    accel_norm_eps: float
    metric_alpha_length_scale: float
    min_metric_alpha: float
    max_metric_scalar: float
    min_metric_scalar: float
    proximity_metric_boost_scalar: float
    proximity_metric_boost_length_scale: float
    quadratic_damping: int


@wp.struct
class CollisionLeafParams:
    damping_gain: float
    damping_std_dev: float
    damping_robustness_eps: float
    damping_velocity_gate_length_scale: float
    repulsion_gain: float
    repulsion_std_dev: float
    metric_modulation_radius: float
    metric_scalar: float
    metric_exploder_std_dev: float
    metric_exploder_eps: float
    margin: float


@wp.func
def sigmoid(z: float):
    """1 / (1 + exp(-z)) without overflow for either sign of z."""
    y = float(0.0)
    if z >= 0.0:
        y = 1.0 / (1.0 + wp.exp(-z))
    else:
        ez = wp.exp(z)
        y = ez / (1.0 + ez)
    return y


@wp.func
def target_rmp(x: wp.vec3, xd: wp.vec3, x0: wp.vec3, p: TargetLeafParams):
    """Target RMP (spec s.2): returns (a, M) for task position x, velocity xd and target x0."""
    d = x0 - x
    rho = wp.length(d)
    a = p.accel_p_gain * d / (rho + p.accel_norm_eps)
    if p.quadratic_damping != 0:
        a = a - p.accel_d_gain * wp.length(xd) * xd
    else:
        a = a - p.accel_d_gain * xd
    n = d / wp.max(rho, 0.1 * p.accel_norm_eps)
    rho_sq = rho * rho
    sa = p.metric_alpha_length_scale
    sb = p.proximity_metric_boost_length_scale
    alpha = (1.0 - p.min_metric_alpha) * wp.exp(-rho_sq / (2.0 * sa * sa)) + p.min_metric_alpha
    beta = wp.exp(-rho_sq / (2.0 * sb * sb))
    boost = beta * p.proximity_metric_boost_scalar + (1.0 - beta)
    eye = wp.identity(n=3, dtype=float)
    metric = boost * (alpha * p.max_metric_scalar * eye + (1.0 - alpha) * p.min_metric_scalar * wp.outer(n, n))
    return a, metric


@wp.func
def collision_rmp(dist: float, dist_rate: float, p: CollisionLeafParams):
    """Collision-avoidance RMP (spec s.3) on the clearance x = max(dist - margin, 0): returns (a, m)."""
    x = wp.max(dist - p.margin, 0.0)
    xd = dist_rate
    gate = sigmoid(-xd / p.damping_velocity_gate_length_scale)  # = 1 - sig(xd / v_d)
    r = p.metric_modulation_radius
    g = float(0.0)
    if x <= r:
        g = (1.0 - x / r) * (1.0 - x / r)
    a = p.repulsion_gain * wp.exp(-x / p.repulsion_std_dev) - p.damping_gain * gate * xd / (
        x / p.damping_std_dev + p.damping_robustness_eps
    )
    m = gate * g * p.metric_scalar / (x / p.metric_exploder_std_dev + p.metric_exploder_eps)
    return a, m
