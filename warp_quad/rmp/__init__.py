"""Riemannian motion policies for ANYmal C legs: the Python face of the Warp kernels in `warp_quad.kernels.rmp`.

Every function is batched over a leading dimension B, takes torch tensors (CPU or CUDA) or numpy arrays and
returns the same kind on the same device. Torch inputs reach the kernels zero-copy through `wp.from_torch`
(float64 inputs are cast to float32 first, which copies); numpy inputs run on Warp's CPU device. Shapes, dtypes and
finiteness are checked with errors that name the bad argument.

Maths and sources: docs/RMP.md. Resolve: the regularised solve qdd = (M + lambda I)^-1 f (see
`warp_quad.kernels.rmpflow` for why; lambda is `reg`, absolute, in metric units).

The environment's action layer uses `LegRMP`, which launches the composite kernel on buffers allocated once.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np
import torch
import warp as wp

from warp_quad.kernels.rmp.leg_kinematics import LegGeometry
from warp_quad.kernels.rmp.leg_rmp import LegRMPSettings, leg_rmp_kernel
from warp_quad.kernels.rmp.batched import (
    closest_points_kernel,
    collision_rmp_kernel,
    leg_kinematics_kernel,
    pullback_kernel,
    resolve_kernel,
    target_rmp_kernel,
)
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


# ----------------------------------------------------------------------------------------------------------------
# array conversion


class _Batch:
    """Collects the arguments of one call: converts to torch, checks kind, device, shape, dtype and finiteness."""

    def __init__(self, func: str):
        wp.init()  # from_torch / device_from_torch need the runtime; a no-op once initialised
        self.func = func
        self.kind = None  # "torch" | "numpy"
        self.device = None
        self.batch = None

    def add(self, name: str, value, tail: tuple, integer: bool = False, check_finite: bool = True) -> torch.Tensor:
        if isinstance(value, torch.Tensor):
            kind, t = "torch", value.detach()
        elif isinstance(value, np.ndarray):
            kind, t = "numpy", None
        else:
            raise RMPInputError(
                f"{self.func}: {name} must be a torch.Tensor or numpy.ndarray, got {type(value).__name__}"
            )
        if self.kind is None:
            self.kind = kind
        elif kind != self.kind:
            raise RMPInputError(f"{self.func}: {name} is a {kind} array but earlier arguments are {self.kind} arrays")
        if kind == "numpy":
            if integer and value.dtype.kind not in "iu" or not integer and value.dtype.kind != "f":
                raise RMPInputError(self._dtype_message(name, str(value.dtype), integer))
            t = torch.from_numpy(np.ascontiguousarray(value))
        else:
            if integer and (t.is_floating_point() or t.is_complex() or t.dtype == torch.bool):
                raise RMPInputError(self._dtype_message(name, str(t.dtype), integer))
            if not integer and t.dtype not in (torch.float32, torch.float64, torch.float16, torch.bfloat16):
                raise RMPInputError(self._dtype_message(name, str(t.dtype), integer))
        if self.device is None:
            self.device = t.device
        elif t.device != self.device:
            raise RMPInputError(f"{self.func}: {name} is on {t.device} but earlier arguments are on {self.device}")
        shape = tuple(t.shape)
        if len(shape) != 1 + len(tail) or any(want is not None and got != want for got, want in zip(shape[1:], tail)):
            free = iter("kn")
            want = "(B, " + ", ".join(next(free) if w is None else str(w) for w in tail) + ")" if tail else "(B,)"
            raise RMPInputError(f"{self.func}: {name} must have shape {want}, got {shape}")
        if self.batch is None:
            self.batch = shape[0]
        elif shape[0] != self.batch:
            raise RMPInputError(f"{self.func}: {name} has batch size {shape[0]} but earlier arguments have {self.batch}")
        t = t.to(torch.int32 if integer else torch.float32).contiguous()
        if check_finite and not integer and t.numel() and not bool(torch.isfinite(t).all()):
            raise RMPInputError(f"{self.func}: {name} contains NaN or inf")
        return t

    def _dtype_message(self, name, got, integer):
        want = "an integer dtype (int32 or int64)" if integer else "a floating dtype (float32 or float64)"
        return f"{self.func}: {name} must have {want}, got {got}"

    def empty(self, *tail) -> torch.Tensor:
        return torch.empty((self.batch, *tail), dtype=torch.float32, device=self.device)

    def finish(self, *outputs):
        if self.kind == "numpy":
            outputs = tuple(o.cpu().numpy() for o in outputs)
        return outputs[0] if len(outputs) == 1 else outputs


def _wp(t: torch.Tensor, dtype=wp.float32):
    return wp.from_torch(t, dtype=dtype, requires_grad=False)


def _launch(kernel, dim, inputs, device: torch.device):
    """Launch on the Warp device of a torch device, ordered after the current torch CUDA stream's work."""
    if math.prod(dim if isinstance(dim, tuple) else (dim,)) == 0:
        return
    wp_device = wp.device_from_torch(device)
    if device.type == "cuda":
        with wp.ScopedStream(wp.stream_from_torch(torch.cuda.current_stream(device))):
            wp.launch(kernel, dim=dim, inputs=inputs, device=wp_device)
    else:
        wp.launch(kernel, dim=dim, inputs=inputs, device=wp_device)


# ----------------------------------------------------------------------------------------------------------------
# leaves, segments, algebra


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


# ----------------------------------------------------------------------------------------------------------------
# leg geometry and kinematics

GEOMETRY_FIELDS = {
    "haa_origin": (NUM_LEGS, 3),
    "hfe_origin": (NUM_LEGS, 3),
    "kfe_origin": (NUM_LEGS, 3),
    "foot_center": (NUM_LEGS, 3),
    "thigh_a": (NUM_LEGS, 3),
    "thigh_b": (NUM_LEGS, 3),
    "thigh_radius": (NUM_LEGS,),
    "shank_a": (NUM_LEGS, 3),
    "shank_b": (NUM_LEGS, 3),
    "shank_radius": (NUM_LEGS,),
    "trunk_a": (2, 3),
    "trunk_b": (2, 3),
    "trunk_radius": (2,),
}
"""Fields of `warp_quad.env.robot.LegGeometry` the kernels read (frames documented there)."""

_GEOMETRY_CACHE: dict = {}


def geometry_arrays(geometry) -> dict[str, np.ndarray]:
    """Validated float32 numpy arrays of a leg geometry given as `robot.LegGeometry` or any object/mapping with
    the fields of GEOMETRY_FIELDS."""
    out = {}
    for name, shape in GEOMETRY_FIELDS.items():
        if isinstance(geometry, Mapping):
            if name not in geometry:
                raise RMPInputError(f"leg geometry lacks field {name!r}; needs {sorted(GEOMETRY_FIELDS)}")
            value = geometry[name]
        else:
            if not hasattr(geometry, name):
                raise RMPInputError(f"leg geometry lacks field {name!r}; needs {sorted(GEOMETRY_FIELDS)}")
            value = getattr(geometry, name)
        if isinstance(value, torch.Tensor):
            value = value.detach().cpu().numpy()
        arr = np.asarray(value, dtype=np.float32)
        if arr.shape != shape:
            raise RMPInputError(f"leg geometry field {name!r} must have shape {shape}, got {arr.shape}")
        if not np.isfinite(arr).all():
            raise RMPInputError(f"leg geometry field {name!r} contains NaN or inf")
        out[name] = arr
    for name in ("thigh_radius", "shank_radius", "trunk_radius"):
        if (out[name] < 0).any():
            raise RMPInputError(f"leg geometry field {name!r} must be >= 0, got {out[name].tolist()}")
    return out


def leg_geometry_to_warp(geometry, device) -> LegGeometry:
    """The `LegGeometry` Warp struct on a Warp device (cached per geometry values and device)."""
    arrays = geometry_arrays(geometry)
    wp_device = wp.get_device(device)
    digest = hashlib.sha1(b"".join(a.tobytes() for a in arrays.values())).hexdigest()
    key = (digest, str(wp_device))
    if key not in _GEOMETRY_CACHE:
        s = LegGeometry()
        for name, arr in arrays.items():
            dtype = wp.vec3 if arr.ndim == 2 else wp.float32
            setattr(s, name, wp.array(arr, dtype=dtype, device=wp_device))
        _GEOMETRY_CACHE[key] = s
    return _GEOMETRY_CACHE[key]


class LegKinematics(NamedTuple):
    """Leg forward kinematics in the trunk frame; points (N, 4, 3), Jacobians (N, 4, 3, 3) wrt (HAA, HFE, KFE)
    with J[..., r, c] = d p_r / d q_c."""

    foot: object
    foot_jacobian: object
    foot_bias_acceleration: object  # Jdot qd of the foot (zero when qd is not given)
    hfe_position: object  # thigh body origin
    kfe_position: object  # shank body origin
    thigh_a: object
    thigh_a_jacobian: object
    thigh_b: object
    thigh_b_jacobian: object
    shank_a: object
    shank_a_jacobian: object
    shank_b: object
    shank_b_jacobian: object


def leg_forward_kinematics(q, geometry, qd=None) -> LegKinematics:
    """FK of all legs: q (N, 4, 3) joint angles (HAA, HFE, KFE per leg in LEGS order), optional qd (N, 4, 3)."""
    b = _Batch("leg_forward_kinematics")
    q = b.add("q", q, (NUM_LEGS, 3))
    qd = torch.zeros_like(q) if qd is None else b.add("qd", qd, (NUM_LEGS, 3))
    geom = leg_geometry_to_warp(geometry, wp.device_from_torch(b.device))
    outs = []
    for field in LegKinematics._fields:
        outs.append(b.empty(NUM_LEGS, 3, 3) if field.endswith("jacobian") else b.empty(NUM_LEGS, 3))
    wp_outs = [_wp(o, wp.mat33 if o.dim() == 4 else wp.vec3) for o in outs]
    _launch(leg_kinematics_kernel, (b.batch, NUM_LEGS), [_wp(q, wp.vec3), _wp(qd, wp.vec3), geom, *wp_outs], b.device)
    return LegKinematics(*b.finish(*outs))


# ----------------------------------------------------------------------------------------------------------------
# composite


def _settings(blend, reg, dt, correction_scale, correction_clip, curvature_fd_step) -> LegRMPSettings:
    checks = {
        "reg": (reg, lambda v: v >= 0, ">= 0"),
        "dt": (dt, lambda v: v > 0, "> 0"),
        "correction_scale": (correction_scale, lambda v: v >= 0, ">= 0"),
        "correction_clip": (correction_clip, lambda v: v > 0, "> 0"),
        "curvature_fd_step": (curvature_fd_step, lambda v: v > 0, "> 0"),
    }
    for name, (value, ok, rule) in checks.items():
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or not ok(value):
            raise RMPInputError(f"leg RMP: {name} must be a finite number {rule}, got {value!r}")
    s = LegRMPSettings()
    s.blend = int(bool(blend))
    s.resolve_reg = float(reg)
    s.dt = float(dt)
    s.correction_scale = float(correction_scale)
    s.correction_clip = float(correction_clip)
    s.curvature_fd_step = float(curvature_fd_step)
    return s


class LegRMP:
    """The composite leg RMP of the `ours` action format, on buffers allocated once.

    For every world n and leg i: the target RMP (choice 0) or the summed collision RMPs (choice 1), or both summed
    by their metrics when `blend`, pulled back to the leg's joints, resolved to qdd and turned into the
    joint-target correction dq = correction_scale * clip(qd dt + qdd dt^2 / 2, +-correction_clip).
    See `warp_quad.kernels.rmp.leg_rmp` for the task maps and curvature terms.

    `launch` takes Warp arrays and only launches (graph-capturable, no host sync); `__call__` takes torch tensors.
    Outputs live in `dq` / `qdd` (Warp, (N, 4) vec3) and `dq_torch` / `qdd_torch` (torch views, (N, 4, 3)),
    overwritten by every call.
    """

    def __init__(
        self,
        num_envs: int,
        geometry,
        *,
        dt: float,
        device="cpu",
        target_params: TargetRMPParams | None = None,
        collision_params: CollisionRMPParams | None = None,
        blend: bool = False,
        reg: float = DEFAULT_RESOLVE_REG,
        correction_scale: float = 1.0,
        correction_clip: float = 0.5,
        curvature_fd_step: float = DEFAULT_CURVATURE_FD_STEP,
        keep_qdd: bool = True,
    ):
        if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
            raise RMPInputError(f"LegRMP: num_envs must be an int >= 1, got {num_envs!r}")
        wp.init()
        self.num_envs = num_envs
        self.device = wp.get_device(device)
        self.geometry = leg_geometry_to_warp(geometry, self.device)
        self.target_params = target_params or TargetRMPParams()
        self.collision_params = collision_params or CollisionRMPParams()
        self.settings = _settings(blend, reg, dt, correction_scale, correction_clip, curvature_fd_step)
        self.dq = wp.zeros((num_envs, NUM_LEGS), dtype=wp.vec3, device=self.device)
        self.qdd = wp.zeros((num_envs if keep_qdd else 0, NUM_LEGS), dtype=wp.vec3, device=self.device)
        self.dq_torch = wp.to_torch(self.dq)
        self.qdd_torch = wp.to_torch(self.qdd) if keep_qdd else None

    def _check(self, name, arr, dtype, shape):
        if not isinstance(arr, wp.array) or arr.dtype != dtype or tuple(arr.shape) != shape:
            got = f"{type(arr).__name__}" if not isinstance(arr, wp.array) else f"dtype {arr.dtype.__name__}, shape {arr.shape}"
            raise RMPInputError(f"LegRMP.launch: {name} must be a wp.array of {dtype.__name__} with shape {shape}, got {got}")
        if arr.device != self.device:
            raise RMPInputError(f"LegRMP.launch: {name} is on {arr.device}, expected {self.device}")

    def launch(self, q, qd, com_trunk, com_target_trunk, choice) -> None:
        """q, qd: (N, 4) vec3; com_trunk, com_target_trunk: (N,) vec3 in the trunk frame; choice: (N, 4) int32
        (0 target, 1 collision; any other value gives qdd = 0). Values are not checked (no host sync)."""
        n = self.num_envs
        self._check("q", q, wp.vec3, (n, NUM_LEGS))
        self._check("qd", qd, wp.vec3, (n, NUM_LEGS))
        self._check("com_trunk", com_trunk, wp.vec3, (n,))
        self._check("com_target_trunk", com_target_trunk, wp.vec3, (n,))
        self._check("choice", choice, wp.int32, (n, NUM_LEGS))
        wp.launch(
            leg_rmp_kernel,
            dim=(n, NUM_LEGS),
            inputs=[
                q,
                qd,
                com_trunk,
                com_target_trunk,
                choice,
                self.geometry,
                self.target_params.to_warp(),
                self.collision_params.to_warp(),
                self.settings,
                self.dq,
                self.qdd,
            ],
            device=self.device,
        )

    def __call__(self, q, qd, com_trunk, com_target_trunk, choice) -> torch.Tensor:
        """Torch version of `launch`: q, qd (N, 4, 3), com_trunk, com_target_trunk (N, 3), choice (N, 4) integer,
        on this layer's device; returns `dq_torch`. Float32 contiguous / int32 tensors pass without a copy."""
        vec = lambda t: _wp(t.detach().to(torch.float32).contiguous(), wp.vec3)  # noqa: E731
        self.launch(
            vec(q),
            vec(qd),
            vec(com_trunk),
            vec(com_target_trunk),
            wp.from_torch(choice.detach().to(torch.int32).contiguous(), dtype=wp.int32),
        )
        return self.dq_torch


def leg_rmp(
    q,
    qd,
    com_trunk,
    com_target_trunk,
    choice,
    geometry,
    *,
    dt: float,
    target_params: TargetRMPParams | None = None,
    collision_params: CollisionRMPParams | None = None,
    blend: bool = False,
    reg: float = DEFAULT_RESOLVE_REG,
    correction_scale: float = 1.0,
    correction_clip: float = 0.5,
    curvature_fd_step: float = DEFAULT_CURVATURE_FD_STEP,
):
    """Composite leg RMP (see `LegRMP`): q, qd (N, 4, 3); com_trunk, com_target_trunk (N, 3) in the trunk frame;
    choice (N, 4) integer in {0, 1} -> (dq, qdd), both (N, 4, 3)."""
    b = _Batch("leg_rmp")
    q, qd = b.add("q", q, (NUM_LEGS, 3)), b.add("qd", qd, (NUM_LEGS, 3))
    com, com_target = b.add("com_trunk", com_trunk, (3,)), b.add("com_target_trunk", com_target_trunk, (3,))
    choice = b.add("choice", choice, (NUM_LEGS,), integer=True)
    if choice.numel() and not bool(((choice == 0) | (choice == 1)).all()):
        bad = torch.unique(choice[(choice != 0) & (choice != 1)]).tolist()
        raise RMPInputError(f"leg_rmp: choice values must be 0 (target) or 1 (collision), got {bad}")
    target_params = target_params or TargetRMPParams()
    collision_params = collision_params or CollisionRMPParams()
    settings = _settings(blend, reg, dt, correction_scale, correction_clip, curvature_fd_step)
    geom = leg_geometry_to_warp(geometry, wp.device_from_torch(b.device))
    dq, qdd = b.empty(NUM_LEGS, 3), b.empty(NUM_LEGS, 3)
    _launch(
        leg_rmp_kernel,
        (b.batch, NUM_LEGS),
        [
            _wp(q, wp.vec3),
            _wp(qd, wp.vec3),
            _wp(com, wp.vec3),
            _wp(com_target, wp.vec3),
            wp.from_torch(choice, dtype=wp.int32),
            geom,
            target_params.to_warp(),
            collision_params.to_warp(),
            settings,
            _wp(dq, wp.vec3),
            _wp(qdd, wp.vec3),
        ],
        b.device,
    )
    return b.finish(dq, qdd)
