"""The composite leg RMP of the `ours` action format: `LegRMP` on buffers allocated once (graph-capturable
launches, what the env's action layer runs) and the one-shot batched `leg_rmp`."""

from __future__ import annotations

import math

import torch
import warp as wp

from warp_quad.kernels.rmp.leg_rmp import LegRMPSettings, leg_rmp_kernel
from warp_quad.rmp.batching import _Batch, _launch, _wp
from warp_quad.rmp.geometry import leg_geometry_to_warp
from warp_quad.rmp.params import (
    DEFAULT_CURVATURE_FD_STEP,
    DEFAULT_RESOLVE_REG,
    NUM_LEGS,
    CollisionRMPParams,
    RMPInputError,
    TargetRMPParams,
)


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
            got = (
                f"{type(arr).__name__}"
                if not isinstance(arr, wp.array)
                else f"dtype {arr.dtype.__name__}, shape {arr.shape}"
            )
            raise RMPInputError(
                f"LegRMP.launch: {name} must be a wp.array of {dtype.__name__} with shape {shape}, got {got}"
            )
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
