"""Arguments of one batched call: torch tensors or numpy arrays in, checked (kind, device, shape, dtype,
finiteness) and handed to Warp zero-copy where possible; the same kind back out."""

from __future__ import annotations

import math

import numpy as np
import torch
import warp as wp

from warp_quad.rmp.params import RMPInputError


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
            raise RMPInputError(
                f"{self.func}: {name} has batch size {shape[0]} but earlier arguments have {self.batch}"
            )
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
