"""A policy's gait captured from its evaluation env as an OpenUSD stage (what `python -m warp_quad.export_usd` writes):
world 0's collision shapes and foot markers, and per control step the body poses, COM targets and foot contacts (and,
for the failure tasks, which legs have failed)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
import warp as wp

from warp_quad.eval.rollout import Policy, make_eval_env
from warp_quad.kernels.conventions import LEGS
from warp_quad.usd.stage import BoxShape, CapsuleShape, FootMarker, SphereShape, write_stage
from warp_quad.utils.file_kinds import STAGE_FORMAT
from warp_quad.utils.provenance import git_revision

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
            shapes.append(
                BoxShape(name, body, tuple(pos.tolist()), tuple(quat.tolist()), tuple((2.0 * scale).tolist()), color)
            )
        elif kind == int(newton.GeoType.SPHERE):
            shapes.append(SphereShape(name, body, tuple(pos.tolist()), float(scale[0]), color))
        else:
            raise ValueError(
                f"shape {name!r} on body {body!r} has Newton type {kind}; the USD capture draws "
                "capsules, boxes and spheres only"
            )
    geometry = env.geometry
    markers = [
        FootMarker(
            leg,
            body_names[int(layout.leg_bodies[i, 2])],
            tuple(geometry.foot_center[i].tolist()),
            CONTACT_MARKER_SCALE * float(geometry.foot_radius[i]),
        )
        for i, leg in enumerate(LEGS)
    ]
    return body_names, shapes, markers


def leg_bodies(env) -> dict[str, list[str]]:
    """Each leg's bodies (hip, thigh, shank) by name, in LEGS order: the shapes the stage tints once the leg fails."""
    model, layout = env.model, env.layout
    return {leg: [_short(model.body_label[int(b)]) for b in layout.leg_bodies[i]] for i, leg in enumerate(LEGS)}


def capture(env, act, samples: int) -> dict[str, np.ndarray | None]:
    """Step ``samples`` control steps; per step the body poses [T, K, B, 7], COM targets [T, K, 3],
    foot contacts [T, K, 4], done flags [T, K] and, for a task with failures, the failed legs [T, K, 4] (else
    None), kept on the device until the end."""
    n, bodies = env.num_envs, env.layout.bodies_per_world
    device = env.device
    poses = torch.zeros(samples, n, bodies, 7, device=device)
    com_targets = torch.zeros(samples, n, 3, device=device)
    contact = torch.zeros(samples, n, 4, dtype=torch.bool, device=device)
    done = torch.zeros(samples, n, dtype=torch.bool, device=device)
    failed = torch.zeros(samples, n, 4, dtype=torch.bool, device=device) if env.task.failure_mode != "none" else None
    obs, state = env.reset()
    with torch.inference_mode():
        for t in range(samples):
            action, _choice = act(obs, state)
            obs, state, _reward, terminated, truncated, info = env.step(action)
            poses[t].copy_(env.body_poses())
            com_targets[t].copy_(info["com_target"])
            contact[t].copy_(info["foot_contact"] > 0.5)
            done[t].copy_(terminated | truncated)
            if failed is not None:
                failed[t].copy_(info["failed_legs"] > 0.5)  # the leg had failed in the step just taken
    return {
        "body_poses": poses.cpu().numpy(),
        "com_targets": com_targets.cpu().numpy(),
        "foot_contact": contact.cpu().numpy(),
        "done": done.cpu().numpy(),
        "failed_legs": failed.cpu().numpy() if failed is not None else None,
    }


def check_spacing(spacing: float) -> None:
    if not math.isfinite(spacing):
        raise ValueError(f"spacing must be a finite distance [m], got {spacing!r}")


def capture_stage(
    policy: Policy, out: Path, *, device: str, seconds: float, envs: int, seed: int, randomize: bool, spacing: float
) -> Path:
    """Roll ``policy`` out for ``seconds`` in ``envs`` worlds and write the stage to ``out`` (checked by the caller)."""
    check_spacing(spacing)
    torch.manual_seed(seed)
    env = make_eval_env(policy, num_envs=envs, device=device, seed=seed, randomize=randomize)
    samples = max(1, int(round(seconds / env.control_dt)))
    body_names, shapes, markers = robot_geometry(env)
    captured = capture(env, policy.make_act(env), samples)
    failure = {}
    if captured["failed_legs"] is not None:
        # play's cyan; imported here, after the env's MuJoCo solver has imported mujoco (importing the renderer
        # earlier would load mujoco before play can choose its OpenGL backend, warp_quad.render.gl_backend)
        from warp_quad.render.renderer import FAILED_LEG_RGBA

        failure = {
            "failed_legs": captured["failed_legs"],
            "leg_bodies": leg_bodies(env),
            "failed_color": tuple(FAILED_LEG_RGBA[:3]),
        }
    metadata = {
        "format": STAGE_FORMAT,
        "task": policy.task,
        "method": policy.method,
        "checkpoint": policy.checkpoint or "",
        "seed": int(seed),
        "device": device,
        "git_revision": git_revision(),
        "control_dt": float(env.control_dt),
        "randomization": bool(randomize),
        "episode_resets": int(captured["done"].sum()),
    }
    return write_stage(
        out,
        body_names=body_names,
        shapes=shapes,
        body_poses=captured["body_poses"],
        com_targets=captured["com_targets"],
        foot_contact=captured["foot_contact"],
        foot_markers=markers,
        capture_rate=1.0 / env.control_dt,
        metadata=metadata,
        spacing=spacing,
        **failure,
    )
