"""Parameters of the two leaf RMPs (validated dataclasses and their Warp structs), the defaults of the resolve and
curvature steps, and the error every `warp_quad.rmp` function raises for bad input."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from warp_quad.kernels.rmp.leaves import CollisionLeafParams, TargetLeafParams

NUM_LEGS = 4
DAMPING_MODES = ("linear", "quadratic")
DEFAULT_RESOLVE_REG = 1.0e-3
"""lambda of (M + lambda I)^-1 f. With the default metric scales below (target metric 0.5..3, collision metric up to
1e3 at contact) it is small against every active leaf yet keeps M + lambda I well inside float32 range
(condition number <= ~1e6)."""
DEFAULT_CURVATURE_FD_STEP = 5.0e-3
"""Joint-space step [rad] of the central difference for the collision curvature term (rounding ~1e-4 relative,
truncation ~ step^2)."""


class RMPInputError(ValueError):
    """An argument of a `warp_quad.rmp` function has the wrong type, shape, dtype or value."""


def _check_params(owner: str, values: dict, positive=(), nonnegative=(), unit=()):
    for name, value in values.items():
        if isinstance(value, str):
            continue
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            raise RMPInputError(f"{owner}.{name} must be a finite number, got {value!r}")
    for name in positive:
        if not values[name] > 0:
            raise RMPInputError(f"{owner}.{name} must be > 0, got {values[name]!r}")
    for name in nonnegative:
        if not values[name] >= 0:
            raise RMPInputError(f"{owner}.{name} must be >= 0, got {values[name]!r}")
    for name in unit:
        if not 0 <= values[name] <= 1:
            raise RMPInputError(f"{owner}.{name} must be in [0, 1], got {values[name]!r}")


@dataclass(frozen=True)
class TargetRMPParams:
    """Target RMP (docs/RMP.md) on the trunk centre of mass relative to the foot, scaled for ANYmal C.

    Sources: Lula RMPflow template (L) and RMP2 (R), see the spec's table. Lengths are for COM errors of a
    0.55 m tall robot (centimetres to a decimetre), metric scales are RMP2's (float32-friendly resolve).
    """

    accel_p_gain: float = 20.0
    """kp [m/s^2]: acceleration magnitude far from the target (L 30, R 50; lowered with eps so the near-target
    spring kp/eps = 400 1/s^2 stays resolvable at 18-50 Hz control)."""
    accel_d_gain: float = 40.0
    """kd [1/s]: linear damping; 2 sqrt(kp/eps) = critical damping of the near-target spring (L 85, R 70)."""
    accel_norm_eps: float = 0.05
    """eps [m]: distance where the spring saturates (L, R 0.075, scaled by ~0.65 for ANYmal's 0.63 m leg)."""
    metric_alpha_length_scale: float = 0.05
    """sigma_a [m]: isotropic-to-directional metric blend length (L, R 0.05; already COM-error sized)."""
    min_metric_alpha: float = 0.03
    """alpha_min: isotropic share far from the target (R 0.03; L 0.01)."""
    max_metric_scalar: float = 1.0
    """mu_near: metric scale at the target (R 1.0; L 1e4, only ratios matter within one resolve)."""
    min_metric_scalar: float = 0.5
    """mu_far: directional metric scale far from the target (R 0.5; L 2500)."""
    proximity_metric_boost_scalar: float = 3.0
    """b: metric boost at the target (R 3; L 20)."""
    proximity_metric_boost_length_scale: float = 0.02
    """sigma_b [m]: boost length (L, R 0.02)."""
    damping: str = "linear"
    """'linear' (kd xd, Lula/RMP2, default) or 'quadratic' (kd |xd| xd, the paper's text)."""

    def __post_init__(self):
        values = asdict(self)
        if self.damping not in DAMPING_MODES:
            raise RMPInputError(f"TargetRMPParams.damping must be one of {DAMPING_MODES}, got {self.damping!r}")
        _check_params(
            "TargetRMPParams",
            values,
            positive=("accel_norm_eps", "metric_alpha_length_scale", "proximity_metric_boost_length_scale"),
            nonnegative=(
                "accel_p_gain",
                "accel_d_gain",
                "max_metric_scalar",
                "min_metric_scalar",
                "proximity_metric_boost_scalar",
            ),
            unit=("min_metric_alpha",),
        )

    def to_warp(self) -> TargetLeafParams:
        return _target_struct(self)


@dataclass(frozen=True)
class CollisionRMPParams:
    """Collision-avoidance RMP (docs/RMP.md) on a capsule clearance, scaled for ANYmal C.

    Lula template (L) and RMP2 (R) agree on every value except metric_scalar; the lengths are already in the
    centimetre range of leg-capsule clearances except the modulation radius, which is scaled down.
    """

    damping_gain: float = 50.0
    """kd: approach damping gain (L, R 50)."""
    damping_std_dev: float = 0.04
    """l_d [m]: damping grows as 1 / (x / l_d + eps_d) near contact (L, R 0.04)."""
    damping_robustness_eps: float = 0.01
    """eps_d: caps the damping gain at kd / eps_d at contact (L, R 0.01)."""
    damping_velocity_gate_length_scale: float = 0.01
    """v_d [m/s]: sigmoid gate width; damping and metric act while approaching (L, R 0.01)."""
    repulsion_gain: float = 800.0
    """kp [m/s^2]: repulsion at contact (L, R 800)."""
    repulsion_std_dev: float = 0.01
    """l_p [m]: repulsion decay length (L, R 0.01)."""
    metric_modulation_radius: float = 0.15
    """r [m]: the metric vanishes beyond this clearance (L, R 0.5 for manipulator obstacles; ANYmal's leg capsules
    sit 0.1-0.5 m apart, so 0.5 would keep every pair active; 0.15 covers the knee-to-trunk gap of the stance)."""
    metric_scalar: float = 1.0
    """mu: priority (R 1.0; L 1e4). May be scaled by a learned output."""
    metric_exploder_std_dev: float = 0.02
    """l_m [m]: metric grows as 1 / (x / l_m + eps_m) near contact (L, R 0.02)."""
    metric_exploder_eps: float = 0.001
    """eps_m: caps the metric at mu / eps_m at contact (L, R 0.001)."""
    margin: float = 0.0
    """[m] subtracted from the capsule clearance before the leaf: x = max(dist - margin, 0)."""

    def __post_init__(self):
        values = asdict(self)
        _check_params(
            "CollisionRMPParams",
            values,
            positive=(
                "damping_std_dev",
                "damping_robustness_eps",
                "damping_velocity_gate_length_scale",
                "repulsion_std_dev",
                "metric_modulation_radius",
                "metric_exploder_std_dev",
                "metric_exploder_eps",
            ),
            nonnegative=("damping_gain", "repulsion_gain", "metric_scalar", "margin"),
        )

    def to_warp(self) -> CollisionLeafParams:
        return _collision_struct(self)


_STRUCT_CACHE: dict = {}


def _target_struct(p: TargetRMPParams) -> TargetLeafParams:
    key = ("target", p)
    if key not in _STRUCT_CACHE:
        s = TargetLeafParams()
        for name, value in asdict(p).items():
            if name != "damping":
                setattr(s, name, float(value))
        s.quadratic_damping = int(p.damping == "quadratic")
        _STRUCT_CACHE[key] = s
    return _STRUCT_CACHE[key]


def _collision_struct(p: CollisionRMPParams) -> CollisionLeafParams:
    key = ("collision", p)
    if key not in _STRUCT_CACHE:
        s = CollisionLeafParams()
        for name, value in asdict(p).items():
            setattr(s, name, float(value))
        _STRUCT_CACHE[key] = s
    return _STRUCT_CACHE[key]
