"""An exported TorchScript policy (python -m warp_quad.export_policy) as a runnable Policy.

The file's metadata holds the training config, so the policy runs in the environment it was trained in, like a
checkpoint does; evaluating the export reproduces the checkpoint's metrics (tests/test_export_policy.py).
"""

from __future__ import annotations

from pathlib import Path

from warp_quad.export.load import load_torchscript_policy
from warp_quad.learn.checkpoint import CheckpointError
from warp_quad.learn.config import TrainConfig, update_from_dict
from warp_quad.learn.methods import method_traits


def exported_policy(path: str | Path, device: str):
    """(method, training config, training samples, make_act) of an exported policy; rollout.load_policy makes
    the Policy of them."""
    module, metadata = load_torchscript_policy(path, device)
    try:
        train_config = update_from_dict(TrainConfig(), metadata["train_config"], source=f"exported policy {str(path)!r}")
    except Exception as error:
        raise CheckpointError(f"exported policy {str(path)!r} holds a config this version cannot use: {error}") from None
    method = metadata["method"]
    traits = method_traits(method)

    def make_act(env):
        def act(obs, state):
            if traits.has_choice:
                choice, offsets = module(obs)
                return (choice, offsets), choice
            return module(state if traits.state_input else obs), None

        return act

    return method, train_config, int(metadata.get("train_samples", 0)), make_act
