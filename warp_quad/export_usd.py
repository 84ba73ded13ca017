"""Capture a gait as an OpenUSD stage.

    python -m warp_quad.export_usd --checkpoint CKPT [--device D] [--seconds 10] [--envs K] [--out gait.usda]
    python -m warp_quad.export_usd --policy zero|random --task walk2 [--envs 3] [--out asset.usdc]

Rolls the policy out (deterministic: the mode of each head) in K worlds and writes a stage with one
Xform per body per robot (time-sampled translate + orient, one time code per control step), the
asset's collision shapes as UsdGeom Capsule / Cube / Sphere, the centre-of-mass target as a yellow
sphere and a contact marker on each foot, red while it touches the ground and green while it does
not. Robots stand side by side along y (--spacing). .usda / .usdc / .usdz by the extension of --out.
Nothing is written unless the whole capture succeeds; an existing --out is replaced only with --overwrite.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import torch
import warp as wp

from warp_quad.cli import add_overwrite_flag, check_input, check_output, command
from warp_quad.sizes import check_usd_size
from warp_quad.utils.cli_args import default_device, finite_float, nonnegative_int, positive_float, positive_int
from warp_quad.utils.file_kinds import POLICY_INPUTS, STAGE_FORMAT, USD_STAGE
from warp_quad.utils.provenance import git_revision
from warp_quad.learn.checkpoint import CheckpointError
from warp_quad.env.config import TASKS
from warp_quad.utils.devices import check_device
from warp_quad.eval.rollout import SCRIPTED_POLICIES, Policy, make_eval_env, policy_from_args
from warp_quad.kernels.conventions import LEGS
from warp_quad.usd.stage import FORMATS, BoxShape, CapsuleShape, FootMarker, SphereShape, stage_summary, write_stage

PROG = "python -m warp_quad.export_usd"
CONTACT_MARKER_SCALE = 1.2  # marker radius relative to the foot sphere, so it shows around the foot


def _short(label: str) -> str:
    return label.rsplit("/", 1)[-1]


def robot_geometry(env) -> tuple[list[str], list, list[FootMarker]]:
    """Body names, collision shapes (in body frames) and foot markers of world 0 of the env's Newton model."""
    import newton

    model, layout = env.model, env.layout
    body_names = [_short(model.body_label[b]) for b in range(layout.bodies_per_world)]
    shape_world = model.shape_world.numpy()
    shape_body = model.shape_body.numpy()
    shape_type = model.shape_type.numpy()
    shape_scale = model.shape_scale.numpy()
    shape_transform = model.shape_transform.numpy()
    shape_color = model.shape_color.numpy() if hasattr(model, "shape_color") else None
    shapes = []
    for i in np.flatnonzero((shape_world == 0) & (shape_body >= 0)):
        name, body = _short(model.shape_label[i]), body_names[int(shape_body[i])]
        pos, quat, scale = shape_transform[i][:3], shape_transform[i][3:], shape_scale[i]
        color = tuple(float(c) for c in shape_color[i][:3]) if shape_color is not None else (0.5, 0.5, 0.5)
        kind = int(shape_type[i])
        if kind == int(newton.GeoType.CAPSULE):
            # Newton capsules lie along the shape frame's z axis, scale = (radius, half height)
            axis = np.asarray(wp.quat_rotate(wp.quat(*quat.tolist()), wp.vec3(0.0, 0.0, 1.0)))
            a, b = pos - scale[1] * axis, pos + scale[1] * axis
            shapes.append(CapsuleShape(name, body, tuple(a.tolist()), tuple(b.tolist()), float(scale[0]), color))
        elif kind == int(newton.GeoType.BOX):  # scale = half extents
            shapes.append(BoxShape(name, body, tuple(pos.tolist()), tuple(quat.tolist()),
                                   tuple((2.0 * scale).tolist()), color))
        elif kind == int(newton.GeoType.SPHERE):
            shapes.append(SphereShape(name, body, tuple(pos.tolist()), float(scale[0]), color))
        else:
            raise ValueError(f"shape {name!r} on body {body!r} has Newton type {kind}; the USD capture draws "
                             "capsules, boxes and spheres only")
    geometry = env.geometry
    markers = [FootMarker(leg, body_names[int(layout.leg_bodies[i, 2])], tuple(geometry.foot_center[i].tolist()),
                          CONTACT_MARKER_SCALE * float(geometry.foot_radius[i])) for i, leg in enumerate(LEGS)]
    return body_names, shapes, markers


def capture(env, act, samples: int) -> dict[str, np.ndarray]:
    """Step ``samples`` control steps; per step the body poses [T, K, B, 7], COM targets [T, K, 3],
    foot contacts [T, K, 4] and done flags [T, K], kept on the device until the end."""
    n, bodies = env.num_envs, env.layout.bodies_per_world
    device = env.device
    poses = torch.zeros(samples, n, bodies, 7, device=device)
    com_targets = torch.zeros(samples, n, 3, device=device)
    contact = torch.zeros(samples, n, 4, dtype=torch.bool, device=device)
    done = torch.zeros(samples, n, dtype=torch.bool, device=device)
    obs, state = env.reset()
    with torch.inference_mode():
        for t in range(samples):
            action, _choice = act(obs, state)
            obs, state, _reward, terminated, truncated, info = env.step(action)
            poses[t].copy_(wp.to_torch(env.state_0.body_q).view(n, bodies, 7))
            com_targets[t].copy_(info["com_target"])
            contact[t].copy_(info["foot_contact"] > 0.5)
            done[t].copy_(terminated | truncated)
    return {"body_poses": poses.cpu().numpy(), "com_targets": com_targets.cpu().numpy(),
            "foot_contact": contact.cpu().numpy(), "done": done.cpu().numpy()}


def export(policy: Policy, out: str | Path, *, device: str, seconds: float, envs: int, seed: int,
           randomize: bool, spacing: float, overwrite: bool = False) -> Path:
    out = check_output(out, "--out", writes=USD_STAGE, suffixes=FORMATS, overwrite=overwrite,
                       inputs=[policy.checkpoint] if policy is not None else [])
    if not math.isfinite(spacing):
        raise ValueError(f"spacing must be a finite distance [m], got {spacing!r}")
    check_usd_size(policy.train_config, seconds=seconds, envs=envs, device=device)
    torch.manual_seed(seed)
    env = make_eval_env(policy, num_envs=envs, device=device, seed=seed, randomize=randomize)
    samples = max(1, int(round(seconds / env.control_dt)))
    body_names, shapes, markers = robot_geometry(env)
    captured = capture(env, policy.make_act(env), samples)
    metadata = {
        "format": STAGE_FORMAT, "task": policy.train_config.task, "method": policy.method, "checkpoint": policy.checkpoint or "",
        "seed": int(seed), "device": device, "git_revision": git_revision(), "control_dt": float(env.control_dt),
        "randomization": bool(randomize), "episode_resets": int(captured["done"].sum()),
    }
    return write_stage(out, body_names=body_names, shapes=shapes, body_poses=captured["body_poses"],
                       com_targets=captured["com_targets"], foot_contact=captured["foot_contact"],
                       foot_markers=markers, capture_rate=1.0 / env.control_dt, metadata=metadata, spacing=spacing)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[2],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", metavar="CKPT", help="learner checkpoint (.pt) to roll out")
    source.add_argument("--policy", choices=SCRIPTED_POLICIES, help="scripted policy, for looking at the asset")
    parser.add_argument("--task", choices=TASKS, help="task (default: the checkpoint's, or walk4)")
    parser.add_argument("--device", help="cpu or cuda:N (default: cuda:0 if available, else cpu)")
    parser.add_argument("--seconds", type=positive_float, default=10.0, help="captured time (default 10 s)")
    parser.add_argument("--envs", type=positive_int, default=1, help="robots side by side (default 1)")
    parser.add_argument("--spacing", type=finite_float, default=2.0, help="distance between robots along y [m] (default 2)")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="seed (default 0)")
    parser.add_argument("--no-randomization", action="store_true", help="switch domain randomisation off")
    parser.add_argument("--out", default="gait.usda", help="output .usda / .usdc / .usdz (default gait.usda)")
    add_overwrite_flag(parser)
    return parser


@command(PROG, CheckpointError)
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    check_input(args.checkpoint, "--checkpoint", POLICY_INPUTS, "a training checkpoint or an exported TorchScript policy")
    device = check_device(args.device or default_device())
    policy = policy_from_args(args.checkpoint, args.policy, args.task, device, args.seed)
    path = export(policy, args.out, device=device, seconds=args.seconds, envs=args.envs, seed=args.seed,
                  randomize=not args.no_randomization, spacing=args.spacing, overwrite=args.overwrite)
    print(stage_summary(path))
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
