"""Checkpoint files: atomic writes, safe loading (torch.load(weights_only=True)), clear errors, and the
trained policy of a checkpoint (`policy_from_checkpoint`) for evaluation and export.

A checkpoint says what it is by its `format` key (CHECKPOINT_FORMAT; a policy-only one also by `exported_from`),
which warp_quad.utils.file_kinds reads without unpickling; a file of another kind is named as such.

A checkpoint is a dict of tensors and plain Python values only, so it loads without unpickling
arbitrary objects. numpy arrays (e.g. numpy's RNG state, or an environment's state) are converted to
tagged tensors on save and back on load.
"""

from __future__ import annotations

import os
import pickle
import random
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from warp_quad.learn.config import complete_stored_config
from warp_quad.learn.methods import MethodView
from warp_quad.learn.networks import ActorCritic, build_policy
from warp_quad.utils.atomic_io import atomic_path
from warp_quad.utils.file_kinds import CHECKPOINT_KINDS, file_kind, with_article

CHECKPOINT_FORMAT = "warp_quad.learn.checkpoint/1"
REQUIRED_KEYS = ("format", "config", "iteration", "samples", "algorithm", "rng", "runner")


class CheckpointError(RuntimeError):
    """A checkpoint file cannot be used; the message names the file and the problem."""


def save_checkpoint(path: str | os.PathLike, payload: dict[str, Any]) -> Path:
    """Write `payload` to `path` atomically (temp file in the same directory + os.replace)."""
    payload = {"format": CHECKPOINT_FORMAT, **payload}
    with atomic_path(path) as temp:
        torch.save(to_saveable(payload), temp)
    return Path(path)


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint written by save_checkpoint; FileNotFoundError / CheckpointError otherwise."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {str(path)!r} does not exist")
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} is not a file")
    if torch.device(map_location).type == "cuda" and not torch.cuda.is_available():
        raise ValueError(
            f"cannot load {str(path)!r} onto {str(map_location)!r}: this machine has no CUDA device torch can use"
        )
    kind = file_kind(path)
    if kind is not None and kind not in CHECKPOINT_KINDS:  # an exported policy, an evaluation JSON, a stage, ...
        raise CheckpointError(f"checkpoint {str(path)!r} is {with_article(kind)}, not a training checkpoint")
    if not _looks_like_torch_file(path):
        raise CheckpointError(
            f"checkpoint {str(path)!r} is corrupt or not a torch checkpoint (not a zip archive: "
            "a text, YAML or truncated file?)"
        )
    try:
        with warnings.catch_warnings():  # torch warns about odd pickle bytes before failing on them: the error says it
            warnings.simplefilter("ignore")
            payload = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:
        # torch's own message suggests weights_only=False, i.e. running whatever the file holds: never pass that on
        if "weights only" in str(e).lower():
            raise CheckpointError(
                f"checkpoint {str(path)!r} holds objects other than tensors and plain values; "
                "it was not written by warp_quad and is not loaded"
            ) from None
        raise CheckpointError(f"checkpoint {str(path)!r} is corrupt (UnpicklingError while reading it)") from None
    except Exception as e:  # torch.load raises many types on damaged archives (IndexError, KeyError, RuntimeError...)
        raise CheckpointError(f"checkpoint {str(path)!r} is corrupt ({type(e).__name__} while reading it)") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise CheckpointError(
            f"checkpoint {str(path)!r} is not a warp_quad learner checkpoint (format {found!r}, expected "
            f"{CHECKPOINT_FORMAT!r})"
        )
    missing = [key for key in REQUIRED_KEYS if key not in payload]
    if missing:
        raise CheckpointError(f"checkpoint {str(path)!r} is incomplete: missing {', '.join(missing)}")
    return from_saveable(payload)


def _looks_like_torch_file(path: Path) -> bool:
    """torch.save writes a zip archive (the legacy format starts with a pickle protocol byte)."""
    if zipfile.is_zipfile(path):
        return True
    with open(path, "rb") as stream:
        return stream.read(1) == b"\x80"


def policy_from_checkpoint(
    path: str | os.PathLike, device: torch.device | str = "cpu"
) -> tuple[ActorCritic, MethodView, dict]:
    """Load a trained policy: (policy in eval mode, its MethodView, the checkpoint's config dict).

    Deterministic env action: view.env_actions(*policy.act_inference(view.actor_obs(obs, state))).
    """
    payload = load_checkpoint(path, map_location=device)
    if "policy_spec" not in payload or "method_view" not in payload:
        raise CheckpointError(f"checkpoint {str(path)!r} has no policy_spec / method_view")
    policy = build_policy(payload["policy_spec"], device)
    if payload.get("actor_only"):  # the critic stays as built: acting never reads it
        missing, unexpected = policy.load_state_dict(payload["algorithm"]["policy"], strict=False)
        absent = [key for key in missing if not key.startswith(CRITIC_KEYS)]
        if absent or unexpected:
            raise CheckpointError(f"actor-only policy {str(path)!r} lacks {absent} / has unknown {unexpected}")
    else:
        policy.load_state_dict(payload["algorithm"]["policy"])
    policy.eval()
    return policy, MethodView(**payload["method_view"]), complete_stored_config(payload["config"])


# ------------------------------------------------------------------------------------- RNG states


def capture_rng_state() -> dict[str, Any]:
    """torch (CPU and every CUDA device), numpy's global and python's random generator states."""
    state = {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
    }
    if torch.cuda.is_available():
        state["torch_cuda"] = torch.cuda.get_rng_state_all()
    return state


def restore_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"].cpu())
    np.random.set_state(tuple(state["numpy"]))
    python_state = state["python"]
    random.setstate((python_state[0], tuple(python_state[1]), python_state[2]))
    if "torch_cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all([s.cpu() for s in state["torch_cuda"]])


# ------------------------------------------------------------------------- weights_only-safe values

_NDARRAY_TAG = "__ndarray__"


def to_saveable(obj: Any) -> Any:
    """Recursively replace numpy arrays / scalars by tensors / Python scalars (tagged for the way back)."""
    if isinstance(obj, np.ndarray):
        # raw bytes: every numpy dtype round-trips exactly
        raw = torch.frombuffer(bytearray(np.ascontiguousarray(obj).tobytes()), dtype=torch.uint8)
        return {_NDARRAY_TAG: raw, "dtype": obj.dtype.str, "shape": list(obj.shape)}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return {key: to_saveable(value) for key, value in obj.items()}
    if isinstance(obj, (list, tuple)):
        converted = [to_saveable(value) for value in obj]
        return converted if isinstance(obj, list) else tuple(converted)
    return obj


def from_saveable(obj: Any) -> Any:
    if isinstance(obj, dict):
        if _NDARRAY_TAG in obj:
            raw = obj[_NDARRAY_TAG].cpu().numpy().tobytes()
            return np.frombuffer(raw, dtype=np.dtype(obj["dtype"])).reshape(obj["shape"]).copy()
        return {key: from_saveable(value) for key, value in obj.items()}
    if isinstance(obj, (list, tuple)):
        converted = [from_saveable(value) for value in obj]
        return converted if isinstance(obj, list) else tuple(converted)
    return obj


# what only the learner needs of a policy: the critic and its state normaliser (the actors act without them)
CRITIC_KEYS = ("critic.", "state_normalizer.")


def export_policy(checkpoint: str | os.PathLike, out: str | os.PathLike, *, actor_only: bool = False) -> Path:
    """Write the trained policy of `checkpoint` alone (networks + normalisers, config, counters) to `out`.

    The result is a checkpoint without optimiser, RNG, runner or environment state (1.5-1.6 MB at the GPU
    network sizes instead of 21 MB at 4096 worlds): `policy_from_checkpoint` and `evaluate --checkpoint` read it,
    `--resume` cannot continue from it. `actor_only` also leaves out the critic (CRITIC_KEYS: 0.74-0.81 MB remain):
    what evaluating, playing and exporting the policy need, marked `actor_only` so no one reads its values.
    """
    payload = load_checkpoint(checkpoint, map_location="cpu")
    if "policy_spec" not in payload or "method_view" not in payload:
        raise CheckpointError(f"checkpoint {str(checkpoint)!r} has no policy_spec / method_view")
    slim = {key: payload[key] for key in ("config", "iteration", "samples", "policy_spec", "method_view")}
    weights = payload["algorithm"]["policy"]
    if actor_only:
        weights = {key: value for key, value in weights.items() if not key.startswith(CRITIC_KEYS)}
    slim.update(
        wall_time=payload.get("wall_time", 0.0),
        algorithm={"policy": weights},
        rng={},
        runner={},
        exported_from=payload.get("exported_from", str(checkpoint)),
        actor_only=bool(actor_only or payload.get("actor_only", False)),
    )
    return save_checkpoint(out, slim)
