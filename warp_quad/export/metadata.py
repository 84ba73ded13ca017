"""What an exported policy file says about itself: inputs, outputs, the action model and the run it came from.

The same JSON goes into both formats (TorchScript: the archive's extra file `warp_quad.json`; ONNX: the model's
metadata_props, key `warp_quad`), so a robot-side runtime needs nothing from this repository to use the policy:

    joint_target = default_joint_q + action_scale * joint_offsets   (+ the chosen RMP's correction, for ours)
    torque       = clip(stiffness * (joint_target - q) - damping * qd, +-effort_limit)
"""

from __future__ import annotations

import json

from warp_quad.env.config import LEGS, EnvConfig
from warp_quad.env.robot import JOINT_NAMES, default_joint_q
from warp_quad.kernels.env.observations import observation_layouts
from warp_quad.learn.methods import MethodView

FORMAT = "warp_quad.policy/1"
METADATA_KEY = "warp_quad"  # ONNX metadata_props key
TORCHSCRIPT_EXTRA_FILE = "warp_quad.json"
CHOICE_NAMES = ("target", "collision")


def layout_fields(layout) -> list[dict]:
    """A VectorLayout's fields as [{name, offset, width, meaning}], for the metadata."""
    return [
        {"name": name, "offset": layout.offset(name), "width": width, "meaning": meaning}
        for name, width, meaning in layout.fields
    ]


def input_spec(view: MethodView, env: EnvConfig) -> dict:
    """Name, shape and feature layout of the one input: per-leg observations (ours / mappo), the critic state (ppo),
    in the layout of the run's task (the failure tasks' end with the failed-leg flags)."""
    obs_layout, state_layout = observation_layouts(env.task.failure_observed)
    if view.state_input:
        return {"name": "state", "shape": ["batch", state_layout.dim], "fields": layout_fields(state_layout)}
    return {
        "name": "obs",
        "shape": ["batch", len(LEGS), obs_layout.dim],
        "fields": layout_fields(obs_layout),
        "legs": "axis 1 holds the legs in the order of 'legs'",
    }


def output_specs(view: MethodView) -> list[dict]:
    offsets = {
        "name": "joint_offsets",
        "shape": ["batch", len(LEGS), 3],
        "dtype": "float32",
        "meaning": "continuous head's mean: joint-position offsets per leg (HAA, HFE, KFE), before action_scale",
    }
    if not view.has_choice:
        return [offsets]
    choice = {
        "name": "rmp_choice",
        "shape": ["batch", len(LEGS)],
        "dtype": "int64",
        "meaning": "argmax of the discrete head: the RMP that drives each leg",
        "values": list(CHOICE_NAMES),
    }
    return [choice, offsets]


def build_metadata(
    view: MethodView, env: EnvConfig, stored_config: dict, *, checkpoint: str, samples: int, revision: str
) -> dict:
    """The metadata of an export: `env` is the run's EnvConfig, `stored_config` its stored run config (kept whole,
    so evaluating the export rebuilds the environment)."""
    return {
        "format": FORMAT,
        "task": env.task.name,
        "method": view.method,
        "checkpoint": checkpoint,
        "train_samples": int(samples),
        "git_revision": revision,
        "input": input_spec(view, env),
        "outputs": output_specs(view),
        "legs": list(LEGS),
        "joints": list(JOINT_NAMES),
        "default_joint_q": default_joint_q().astype(float).round(6).tolist(),
        "action_scale": env.sim.action_scale,
        "clip_actions": env.sim.clip_actions,
        "stiffness": env.sim.stiffness,
        "damping": env.sim.damping,
        "effort_limit": env.sim.effort_limit,
        "control_dt": env.sim.dt * env.sim.decimation,
        "rmp_layer": view.has_choice,
        "train_config": stored_config,  # rebuilds the training environment (evaluate uses it)
    }


def metadata_json(metadata: dict) -> str:
    return json.dumps(metadata, sort_keys=False)
