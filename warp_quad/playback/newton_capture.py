"""Roll a policy out in the Newton environment and keep the trajectory in MuJoCo's qpos layout."""

from __future__ import annotations

import numpy as np
import torch

from warp_quad.playback.trajectory import Trajectory
from warp_quad.render.scene import RenderScene


def qpos_from_joint_q(joint_q: np.ndarray, env, scene: RenderScene) -> np.ndarray:
    """Newton joint coordinates [K, coords_per_world] -> MuJoCo qpos [K, nq], matched by joint name."""
    layout = env.layout
    root = joint_q[:, layout.root_coord : layout.root_coord + 7]
    qpos = np.zeros((joint_q.shape[0], scene.model.nq))
    qpos[:, scene.root_qpos : scene.root_qpos + 3] = root[:, :3]
    qpos[:, scene.root_qpos + 3] = root[:, 6]  # Newton/Warp quaternions are (x, y, z, w); MuJoCo's (w, x, y, z)
    qpos[:, scene.root_qpos + 4 : scene.root_qpos + 7] = root[:, 3:6]
    qpos[:, scene.joint_qpos] = joint_q[:, layout.joint_coord.ravel()]  # both in JOINT_NAMES order
    return qpos


def capture_newton(env, act, steps: int, scene: RenderScene, on_step=None) -> Trajectory:
    """Roll ``act`` out for ``steps`` control steps; records stay on the env's device until the end (as export_usd)."""
    n, coords, device = env.num_envs, env.layout.coords_per_world, env.device
    joint_q = torch.zeros(steps + 1, n, coords, device=device)
    com_target = torch.zeros(steps + 1, n, 3, device=device)
    contact = torch.zeros(steps + 1, n, 4, dtype=torch.bool, device=device)
    reset = torch.zeros(steps + 1, n, dtype=torch.bool, device=device)
    reset[0] = True
    failed = torch.zeros(steps + 1, n, 4, dtype=torch.bool, device=device)

    obs, state = env.reset()
    joint_q[0].copy_(env.joint_positions())
    with torch.inference_mode():
        for t in range(1, steps + 1):
            action, _choice = act(obs, state)
            obs, state, _reward, terminated, truncated, info = env.step(action)
            joint_q[t].copy_(env.joint_positions())
            com_target[t].copy_(info["com_target"])
            contact[t].copy_(info["foot_contact"] > 0.5)
            reset[t].copy_(terminated | truncated)
            failed[t].copy_(info["failed_legs"] > 0.5)
            if on_step is not None:
                on_step()
    com_target[0].copy_(com_target[1])  # the target is first reported by a step (steps >= 1)
    joint_q = joint_q.cpu().numpy()
    qpos = np.stack([qpos_from_joint_q(joint_q[t], env, scene) for t in range(steps + 1)])
    return Trajectory(
        qpos=qpos,
        com_target=com_target.cpu().numpy(),
        foot_contact=contact.cpu().numpy(),
        reset=reset.cpu().numpy(),
        control_dt=float(env.control_dt),
        penalised_legs=tuple(env.task.penalised_legs),
        failed_legs=failed.cpu().numpy() if env.task.failure_mode != "none" else None,
    )
