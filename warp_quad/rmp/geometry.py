"""Leg geometry as the kernels read it (validated arrays, the cached Warp struct) and batched leg forward kinematics."""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
import torch
import warp as wp

from warp_quad.kernels.rmp.batched import leg_kinematics_kernel
from warp_quad.kernels.rmp.leg_kinematics import LegGeometry
from warp_quad.rmp.batching import _Batch, _launch, _wp
from warp_quad.rmp.params import NUM_LEGS, RMPInputError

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
"""Fields of `warp_quad.env.robot.RobotGeometry` the kernels read (frames documented there)."""

_GEOMETRY_CACHE: dict = {}


def geometry_arrays(geometry) -> dict[str, np.ndarray]:
    """Validated float32 numpy arrays of a leg geometry given as `warp_quad.env.robot.RobotGeometry` or any
    object/mapping with the fields of GEOMETRY_FIELDS."""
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
