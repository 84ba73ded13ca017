"""What a file is, read from its first bytes: the kinds of file warp_quad writes, for errors about a wrong input
("--resume 'x.json' is an evaluation JSON; --resume needs a training checkpoint") or an output in the way.

Every file the project writes says what it is: a training checkpoint its `format` key (warp_quad.learn.checkpoint),
an exported policy its metadata (warp_quad.export.metadata), an evaluation JSON its `schema`, a USD stage its own
header (and `format` in its customLayerData), a video its container. Reading never unpickles anything.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

TRAINING_CHECKPOINT = "training checkpoint"
POLICY_CHECKPOINT = "policy checkpoint (a training checkpoint's policy alone)"
TORCH_FILE = "torch file not written by warp_quad"
EXPORTED_TORCHSCRIPT = "exported policy (TorchScript)"
TORCHSCRIPT_FILE = "TorchScript file not written by warp_quad"
EXPORTED_ONNX = "exported policy (ONNX)"
EVALUATION_JSON = "evaluation JSON"
SIM2SIM_JSON = "sim-to-sim JSON"
USD_STAGE = "USD stage"
VIDEO = "video"
PNG_IMAGE = "PNG image"
CHECKPOINT_KINDS = (TRAINING_CHECKPOINT, POLICY_CHECKPOINT, TORCH_FILE)  # never replaced by a command's output
POLICY_INPUTS = (TRAINING_CHECKPOINT, POLICY_CHECKPOINT, EXPORTED_TORCHSCRIPT)  # what evaluate, play, export_usd run

# the markers, as their writers define them (tests/test_output_safety.py checks they agree)
CHECKPOINT_MARKER = b"warp_quad.learn.checkpoint/"
POLICY_CHECKPOINT_MARKER = b"exported_from"
TORCHSCRIPT_METADATA = "warp_quad.json"
EVALUATION_SCHEMA = "warp_quad.evaluation/"
SIM2SIM_SCHEMA = "warp_quad.sim2sim/"
STAGE_FORMAT = "warp_quad.stage/1"
_JSON_LIMIT = 64 * 2**20  # larger JSON files are not read to name them


def with_article(kind: str) -> str:
    return ("an " if kind[0] in "aeioAEIO" else "a ") + kind  # "a USD stage"


def file_kind(path: str | os.PathLike) -> str | None:
    """The kind of an existing file (one of the names above), or None: missing, unreadable or not recognised."""
    path = Path(path)
    try:
        if not path.is_file():
            return None
        with open(path, "rb") as stream:
            head = stream.read(16)
        if zipfile.is_zipfile(path):
            return _zip_kind(path)
        return _plain_kind(path, head)
    except (OSError, zipfile.BadZipFile):
        return None


def _zip_kind(path: Path) -> str | None:
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
        if any(name.endswith((".usdc", ".usda")) for name in names):
            return USD_STAGE  # .usdz
        if any(name.endswith(f"/extra/{TORCHSCRIPT_METADATA}") for name in names):
            return EXPORTED_TORCHSCRIPT
        if any("/code/" in name or name.endswith("/constants.pkl") for name in names):
            return TORCHSCRIPT_FILE
        pickles = [name for name in names if name == "data.pkl" or name.endswith("/data.pkl")]
        if not pickles:
            return None
        data = archive.read(pickles[0])  # the pickled structure only; tensors are other entries
    if CHECKPOINT_MARKER not in data:
        return TORCH_FILE
    return POLICY_CHECKPOINT if POLICY_CHECKPOINT_MARKER in data else TRAINING_CHECKPOINT


def _plain_kind(path: Path, head: bytes) -> str | None:
    if head[4:8] == b"ftyp" or head[:6] in (b"GIF87a", b"GIF89a"):
        return VIDEO
    if head.startswith(b"\x89PNG"):
        return PNG_IMAGE
    if head.startswith(b"#usda") or head.startswith(b"PXR-USDC"):
        return USD_STAGE
    if path.suffix.lower() == ".onnx" and head[:1] == b"\x08":  # protobuf: field 1 (ir_version) first
        return EXPORTED_ONNX
    if head.lstrip()[:1] == b"{" and path.stat().st_size <= _JSON_LIMIT:
        try:
            schema = str(json.loads(path.read_text(encoding="utf-8")).get("schema", ""))
        except (ValueError, AttributeError, UnicodeDecodeError):
            return None
        if schema.startswith(EVALUATION_SCHEMA):
            return EVALUATION_JSON
        if schema.startswith(SIM2SIM_SCHEMA):
            return SIM2SIM_JSON
    return None
