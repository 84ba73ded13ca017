"""Write a deterministic actor as TorchScript or ONNX, atomically, with the metadata inside the file."""

from __future__ import annotations

import warnings
from pathlib import Path

import torch
from torch import nn

from warp_quad.export.metadata import METADATA_KEY, TORCHSCRIPT_EXTRA_FILE, metadata_json
from warp_quad.utils.atomic_io import atomic_path

FORMATS = ("torchscript", "onnx")
ONNX_OPSET = 17


class MissingExportDependency(RuntimeError):
    """onnx is not installed (it is the optional [export] extra)."""


def write_torchscript(module: nn.Module, metadata: dict, out: str | Path) -> Path:
    with atomic_path(out) as temp, warnings.catch_warnings():
        # torch 2.9+ marks TorchScript deprecated, but it is what C++ (libtorch) runtimes on robots load
        warnings.simplefilter("ignore", DeprecationWarning)
        scripted = torch.jit.script(module)
        torch.jit.save(scripted, str(temp), _extra_files={TORCHSCRIPT_EXTRA_FILE: metadata_json(metadata)})
    return Path(out)


def write_onnx(module: nn.Module, metadata: dict, out: str | Path, example: torch.Tensor) -> Path:
    try:
        import onnx
    except ImportError:
        raise MissingExportDependency('ONNX export needs the onnx package: pip install -e ".[export]"') from None
    input_name = metadata["input"]["name"]
    output_names = [o["name"] for o in metadata["outputs"]]
    with atomic_path(out) as temp, warnings.catch_warnings():
        # the TorchScript-based exporter needs no onnxscript and traces this small static graph exactly
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            module,
            (example,),
            str(temp),
            dynamo=False,
            input_names=[input_name],
            output_names=output_names,
            opset_version=ONNX_OPSET,
            dynamic_axes={name: {0: "batch"} for name in [input_name, *output_names]},
        )
        model = onnx.load(str(temp))
        entry = model.metadata_props.add()
        entry.key, entry.value = METADATA_KEY, metadata_json(metadata)
        onnx.checker.check_model(model)
        onnx.save(model, str(temp))
    return Path(out)
