"""walk4 / walk3 / walk2 / walk1: which legs are penalised, where the centre-of-mass target goes, which way is up.

The paper's four tasks, with metric numbers chosen for our asset (docs/ENVIRONMENT.md, "Tasks", says why):

| task  | penalised legs | COM target height | target speed | posture axis    |
|-------|----------------|-------------------|--------------|-----------------|
| walk4 | none           | 0.45 m            | 0.30 m/s     | trunk z up      |
| walk3 | LF             | 0.45 m            | 0.20 m/s     | trunk z up      |
| walk2 | LF, RF         | 0.75 m            | 0.10 m/s     | trunk x up      |
| walk1 | LF, RF, RH     | 0.70 m            | 0.05 m/s     | trunk x up      |
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from warp_quad.env.config import TASKS, TaskConfig
from warp_quad.kernels.conventions import LEGS

__all__ = ["Task", "make_task", "TASKS"]

POSTURE_AXIS_VECTORS = {"z": (0.0, 0.0, 1.0), "x": (1.0, 0.0, 0.0)}


@dataclass(frozen=True)
class Task:
    """A task as the kernels need it."""

    name: str
    penalised_legs: tuple
    penalised_mask: np.ndarray  # [4] float32, 1 for penalised legs, in LEGS order
    posture_axis: tuple  # trunk-frame axis that should point along world z
    target_height: float
    target_speed: float
    max_tilt: float
    episode_seconds: float
    gap_decay: float
    reward_weights: dict  # term name -> weight, REWARD_TERMS order
    min_base_height: float
    contact_height: float
    end_on_penalised_contact: bool


def make_task(cfg: TaskConfig) -> Task:
    mask = np.array([1.0 if leg in cfg.penalised_legs else 0.0 for leg in LEGS], dtype=np.float32)
    return Task(
        name=cfg.name,
        penalised_legs=tuple(cfg.penalised_legs),
        penalised_mask=mask,
        posture_axis=POSTURE_AXIS_VECTORS[cfg.posture_axis],
        target_height=float(cfg.target_height),
        target_speed=float(cfg.target_speed),
        max_tilt=float(cfg.max_tilt),
        episode_seconds=float(cfg.episode_seconds),
        gap_decay=float(cfg.gap_decay),
        reward_weights=dict(cfg.reward_weights),
        min_base_height=float(cfg.min_base_height),
        contact_height=float(cfg.contact_height),
        end_on_penalised_contact=bool(cfg.end_on_penalised_contact),
    )
