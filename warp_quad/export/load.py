"""Read an exported TorchScript policy back: the module and its metadata (evaluate and play run these)."""

from __future__ import annotations

import json
import warnings
import zipfile
from pathlib import Path

import torch

from warp_quad.export.metadata import FORMAT, TORCHSCRIPT_EXTRA_FILE


def is_torchscript_policy(path: str | Path) -> bool:
    """True for a TorchScript archive written by export_policy (a zip holding our extra metadata file)."""
    try:
        with zipfile.ZipFile(path) as archive:
            return any(name.endswith(f"/extra/{TORCHSCRIPT_EXTRA_FILE}") for name in archive.namelist())
    except (zipfile.BadZipFile, OSError):
        return False


def load_torchscript_policy(path: str | Path, device: str = "cpu") -> tuple[torch.jit.ScriptModule, dict]:
    extra = {TORCHSCRIPT_EXTRA_FILE: ""}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # torch 2.9+ deprecates TorchScript; it still loads
        module = torch.jit.load(str(path), map_location=device, _extra_files=extra)
    metadata = json.loads(extra[TORCHSCRIPT_EXTRA_FILE])
    if metadata.get("format") != FORMAT:
        raise ValueError(
            f"{str(path)!r} is a TorchScript file of format {metadata.get('format')!r}, expected {FORMAT!r}"
        )
    return module.eval(), metadata
