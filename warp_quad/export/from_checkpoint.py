"""Checkpoint -> exported policy file (what `python -m warp_quad.export_policy` does)."""

from __future__ import annotations

from pathlib import Path

import torch

from warp_quad.export.actor import deterministic_actor
from warp_quad.export.metadata import build_metadata
from warp_quad.export.writers import FORMATS, write_onnx, write_torchscript
from warp_quad.learn.checkpoint import CheckpointError, load_checkpoint, policy_from_checkpoint
from warp_quad.learn.config import stored_env_config
from warp_quad.utils.provenance import git_revision

SUFFIX_FORMAT = {".onnx": "onnx", ".pt": "torchscript", ".ts": "torchscript", ".torchscript": "torchscript"}


def format_of(out: str | Path, requested: str | None) -> str:
    """The export format: --format, else from the extension of --out; ValueError names what is allowed."""
    if requested is not None:
        if requested not in FORMATS:
            raise ValueError(f"unknown format {requested!r}; allowed: {', '.join(FORMATS)}")
        return requested
    suffix = Path(out).suffix.lower()
    if suffix not in SUFFIX_FORMAT:
        raise ValueError(
            f"--out {str(out)!r}: cannot tell the format from {suffix or 'no extension'!r}; "
            f"pass --format {' or '.join(FORMATS)} or use .onnx / .pt"
        )
    return SUFFIX_FORMAT[suffix]


def load_trained_actor(checkpoint: str | Path):
    """(export module, metadata, example input) of a learner checkpoint."""
    path = Path(checkpoint)
    policy, view, config = policy_from_checkpoint(path, device="cpu")
    try:
        env, stored = stored_env_config(config, source=f"checkpoint {str(path)!r}")
    except Exception as error:  # the stored config does not fit this code
        raise CheckpointError(f"checkpoint {str(path)!r} holds a config this version cannot use: {error}") from None
    samples = int(load_checkpoint(path, map_location="cpu").get("samples", 0))
    metadata = build_metadata(view, env, stored, checkpoint=str(path), samples=samples, revision=git_revision())
    module = deterministic_actor(policy, view)
    example = torch.zeros([2, *metadata["input"]["shape"][1:]])
    return module, metadata, example


def export_checkpoint(checkpoint: str | Path, out: str | Path, fmt: str) -> Path:
    module, metadata, example = load_trained_actor(checkpoint)
    if fmt == "onnx":
        return write_onnx(module, metadata, out, example)
    return write_torchscript(module, metadata, out)
