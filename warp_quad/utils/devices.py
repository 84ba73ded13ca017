"""The one device check: a device name is 'cpu', 'cuda' or 'cuda:N'.

A device exists when torch and Warp both see it."""

from __future__ import annotations

from warp_quad.utils.config import ConfigError

DEVICE_FORMAT = "'cpu', 'cuda' or 'cuda:N'"


def canonical_device(device) -> str:
    """'cpu' or 'cuda:N' ('cuda' means cuda:0); ConfigError for anything else. Does not look at the machine."""
    if device == "cpu":
        return device
    if isinstance(device, str) and (device == "cuda" or (device.startswith("cuda:") and device[5:].isdigit())):
        return "cuda:0" if device == "cuda" else device
    raise ConfigError(f"unknown device {device!r}: use {DEVICE_FORMAT}")


def available_devices() -> list[str]:
    """'cpu' and every CUDA device both torch and Warp can use on this machine."""
    import torch
    import warp as wp

    from warp_quad.utils.warp_log import quiet_warp_module_log

    quiet_warp_module_log()  # initialising Warp would print its banner on the console
    warp_cuda = {d.alias for d in wp.get_cuda_devices()}
    torch_cuda = {f"cuda:{i}" for i in range(torch.cuda.device_count())} if torch.cuda.is_available() else set()
    return ["cpu", *sorted(warp_cuda & torch_cuda, key=lambda name: int(name[5:]))]


def check_device(device) -> str:
    """The canonical name of a device this machine has; ConfigError naming the ones it has otherwise."""
    name = canonical_device(device)
    if name == "cpu":
        return name
    available = available_devices()
    if name not in available:
        import torch

        hint = "" if torch.cuda.is_available() else f" (torch {torch.__version__} sees no CUDA device)"
        raise ConfigError(f"unknown device {device!r}: this machine has {', '.join(available)}{hint}")
    return name
