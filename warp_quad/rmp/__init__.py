"""Riemannian motion policies for ANYmal C legs: the Python face of the Warp kernels in `warp_quad.kernels.rmp`.

Every function is batched over a leading dimension B, takes torch tensors (CPU or CUDA) or numpy arrays and
returns the same kind on the same device. Torch inputs reach the kernels zero-copy through `wp.from_torch`
(float64 inputs are cast to float32 first, which copies); numpy inputs run on Warp's CPU device. Shapes, dtypes and
finiteness are checked with errors that name the bad argument.

Maths and sources: docs/RMP.md. Resolve: the regularised solve qdd = (M + lambda I)^-1 f (see
`warp_quad.kernels.rmp.rmpflow` for why; lambda is `reg`, absolute, in metric units).

The environment's action layer uses `LegRMP`, which launches the composite kernel on buffers allocated once.

Modules: `params` (leaf parameters, defaults, RMPInputError), `batching` (argument checks and zero-copy hand-over),
`primitives` (leaves, closest points, pullback, resolve), `geometry` (leg geometry, forward kinematics), `leg`
(the composite leg RMP), `reference` (the independent torch implementation the tests compare against).
"""

from warp_quad.rmp.geometry import (
    GEOMETRY_FIELDS,
    LegKinematics,
    geometry_arrays,
    leg_forward_kinematics,
    leg_geometry_to_warp,
)
from warp_quad.rmp.leg import LegRMP, leg_rmp
from warp_quad.rmp.params import (
    DAMPING_MODES,
    DEFAULT_CURVATURE_FD_STEP,
    DEFAULT_RESOLVE_REG,
    NUM_LEGS,
    CollisionRMPParams,
    RMPInputError,
    TargetRMPParams,
)
from warp_quad.rmp.primitives import closest_points, collision_rmp, pullback, resolve, target_rmp

__all__ = [
    "DAMPING_MODES",
    "DEFAULT_CURVATURE_FD_STEP",
    "DEFAULT_RESOLVE_REG",
    "GEOMETRY_FIELDS",
    "NUM_LEGS",
    "CollisionRMPParams",
    "LegKinematics",
    "LegRMP",
    "RMPInputError",
    "TargetRMPParams",
    "closest_points",
    "collision_rmp",
    "geometry_arrays",
    "leg_forward_kinematics",
    "leg_geometry_to_warp",
    "leg_rmp",
    "pullback",
    "resolve",
    "target_rmp",
]
