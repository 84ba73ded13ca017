"""An exported TorchScript policy (python -m warp_quad.export_policy) as a runnable Policy.

The file's metadata holds the run's stored config, whose EnvConfig the policy runs in, as a checkpoint's does;
evaluating the export reproduces the checkpoint's metrics (tests/test_export_policy.py).
"""

from __future__ import annotations

from pathlib import Path

from warp_quad.export.load import load_torchscript_policy
from warp_quad.learn.checkpoint import CheckpointError
from warp_quad.learn.config import stored_env_config
from warp_quad.learn.methods import method_traits


def exported_policy(path: str | Path, device: str):
    """(method, EnvConfig, training samples, make_act) of an exported policy; rollout.load_policy makes the
    Policy of them."""
    module, metadata = load_torchscript_policy(path, device)
    try:
        env_config, _ = stored_env_config(metadata["train_config"], source=f"exported policy {str(path)!r}")
    except Exception as error:
        raise CheckpointError(
            f"exported policy {str(path)!r} holds a config this version cannot use: {error}"
        ) from None
    method = metadata["method"]
    traits = method_traits(method)

    def make_act(env):
        def act(obs, state):
            if traits.has_choice:
                choice, offsets = module(obs)
                return (choice, offsets), choice
            return module(state if traits.state_input else obs), None

        return act

    return method, env_config, int(metadata.get("train_samples", 0)), make_act
