"""A rollout kept for rendering: per control step and world, MuJoCo-layout qpos and what the markers show."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Trajectory:
    """States 0..T of K worlds (state 0: after the reset; state t: after control step t)."""

    qpos: np.ndarray  # [T+1, K, nq] MuJoCo layout (free joint: position, quaternion w x y z; then the joints)
    com_target: np.ndarray  # [T+1, K, 3]
    foot_contact: np.ndarray  # [T+1, K, 4] bool
    reset: np.ndarray  # [T+1, K] bool: the world was reset into this state (the camera jumps)
    control_dt: float
    penalised_legs: tuple
    failed_legs: np.ndarray | None = None  # [T+1, K, 4] bool: the leg had failed by this state (failure tasks)

    @property
    def num_worlds(self) -> int:
        return self.qpos.shape[1]

    def frame_states(self, fps: float) -> np.ndarray:
        """Index of the state shown in each video frame: frame k shows simulated time k / fps (real-time playback)."""
        steps = self.qpos.shape[0] - 1
        frames = max(1, int(np.floor(steps * self.control_dt * fps + 1e-9)))
        return np.minimum(np.rint(np.arange(frames) / (fps * self.control_dt)).astype(np.int64), steps)
