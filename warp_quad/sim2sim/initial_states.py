"""The Newton env's per-episode draws (start pose, centre-of-mass target, PD gain scales, static joint errors, the
leg failure),
read after its reset, so that the MuJoCo engine starts the very same episodes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class InitialStates:
    root_position: np.ndarray  # [K, 3]
    root_quat_wxyz: np.ndarray  # [K, 4]
    target_origin: np.ndarray  # [K, 3]
    target_heading: np.ndarray  # [K, 3]
    stiffness_scale: np.ndarray  # [K]
    damping_scale: np.ndarray  # [K]
    joint_static_error: np.ndarray  # [K, 4, 3]
    failure_step: np.ndarray  # [K] int (failure tasks; no failure where failure_legs is all 0)
    failure_legs: np.ndarray  # [K, 4]


def newton_initial_states(env) -> InitialStates:
    """Reset ``env`` (a QuadrupedEnv) and read what its reset kernel drew for every world."""
    env.reset()
    layout = env.layout
    joint_q = env.joint_positions().cpu().numpy()
    root = joint_q[:, layout.root_coord : layout.root_coord + 7].astype(np.float64)
    read = lambda name: getattr(env.views, name).cpu().numpy().astype(np.float64)  # noqa: E731
    return InitialStates(
        root_position=root[:, :3],
        root_quat_wxyz=np.concatenate([root[:, 6:7], root[:, 3:6]], axis=1),  # Warp stores (x, y, z, w)
        target_origin=read("target_origin"),
        target_heading=read("target_heading"),
        stiffness_scale=read("stiffness_scale"),
        damping_scale=read("damping_scale"),
        joint_static_error=read("joint_static_error"),
        failure_step=env.views.failure_step.cpu().numpy().copy(),
        failure_legs=read("failure_legs"),
    )
