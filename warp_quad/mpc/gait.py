"""The MPC's reference gait: which legs step, in which order, from the task; its foot-height cost
(`warp_quad/kernels/env/gait.py`) and its joint-space swing prior (`SwingPrior`).

The task's supporting legs (those it does not penalise) share the gait: four legs trot (diagonal pairs half a
cycle apart, half the cycle in stance), three step one at a time (a third of a cycle apart, two thirds in stance),
two alternate. One supporting leg cannot step without hopping, so walk1 gets no reference.

The swing prior is a feed-forward stepping pattern under the planner's offsets: in a leg's swing its hip and knee
flex further along the standing pose's own signs (knee twice the hip, which lifts the foot nearly straight up),
by swing_lift * sin(pi * s) rad at the hip, s the share of the swing done; the task's penalised legs are held at
the swing's peak (walk3's lifted leg off the ground from the start). The planner then searches for offsets
that steer the stepping robot rather than for a step itself, which 16-64 random knot sequences did not find.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import warp as wp

from warp_quad.kernels.conventions import LEGS
from warp_quad.kernels.env.gait import GaitReference
from warp_quad.mpc.config import PlannerConfig

TROT_PHASE = {"LF": 0.0, "RF": 0.5, "LH": 0.5, "RH": 0.0}


def leg_phases(penalised: tuple[float, ...]) -> tuple[list[float], list[float], float] | None:
    """(phase offset per leg, 1 for the legs in the gait, stance share) for a task's penalised mask in LEGS
    order, or None where fewer than two legs support the robot."""
    supporting = [leg for leg, p in zip(LEGS, penalised) if p == 0]
    if len(supporting) < 2:
        return None
    if len(supporting) == 4:
        return [TROT_PHASE[leg] for leg in LEGS], [1.0] * 4, 0.5
    step = {leg: i / len(supporting) for i, leg in enumerate(supporting)}
    phases = [step.get(leg, 0.0) for leg in LEGS]
    active = [1.0 if leg in step else 0.0 for leg in LEGS]
    return phases, active, 1.0 - 1.0 / len(supporting)


def gait_reference(cfg: PlannerConfig, penalised: tuple[float, ...], control_dt: float) -> GaitReference | None:
    """The kernel's struct, or None when the planner's objective has no gait term (gait_weight 0, or walk1)."""
    layout = leg_phases(penalised)
    if cfg.gait_weight == 0 or layout is None:
        return None
    phases, active, duty = layout
    gait = GaitReference()
    gait.leg_phase = wp.vec4(*phases)
    gait.leg_active = wp.vec4(*active)
    gait.period = float(cfg.gait_period)
    gait.duty = float(duty)
    gait.height = float(cfg.gait_height)
    gait.tolerance = float(cfg.gait_tolerance)
    gait.weight = float(cfg.gait_weight)
    gait.control_dt = float(control_dt)
    return gait


class SwingPrior:
    """Joint offsets [H, E, 12] (action units) of the stepping pattern for H control steps from each robot's
    episode step, added to every candidate's actions and to the robot's own. `build` returns None where
    swing_lift is 0 or the task has no gait (walk1)."""

    def __init__(self, layout, period: float, lift: float, default_q: np.ndarray, action_scale: float, dt, device):
        phases, active, duty = layout
        self.phase = torch.tensor(phases, dtype=torch.float32, device=device)  # [4]
        self.active = torch.tensor(active, dtype=torch.float32, device=device)
        self.held = 1.0 - self.active  # the task's penalised legs: held at the swing's peak, off the ground
        self.duty, self.period, self.control_dt = float(duty), float(period), float(dt)
        flex = np.sign(default_q) * np.array([0.0, 1.0, 2.0], dtype=np.float32)  # HAA, HFE, KFE per leg
        self.direction = torch.tensor(flex * lift / action_scale, dtype=torch.float32, device=device)  # [4, 3]

    @classmethod
    def build(cls, cfg: PlannerConfig, penalised, default_q, action_scale: float, control_dt: float, device):
        layout = leg_phases(penalised)
        if cfg.swing_lift == 0 or layout is None:
            return None
        return cls(layout, cfg.gait_period, cfg.swing_lift, default_q, action_scale, control_dt, device)

    def offsets(self, episode_step: torch.Tensor, steps: int) -> torch.Tensor:
        """[steps, E, 12]: the prior at episode steps episode_step + 0 .. steps - 1."""
        ahead = torch.arange(steps, device=episode_step.device).view(-1, 1)
        seconds = (episode_step.view(1, -1) + ahead).to(torch.float32) * self.control_dt  # [steps, E]
        phase = torch.frac(seconds.unsqueeze(-1) / self.period + self.phase)  # [steps, E, 4]
        swing = ((phase - self.duty) / (1.0 - self.duty)).clamp_min(0.0)  # 0 through the stance: sin(0) = 0
        lift = torch.sin(math.pi * swing) * self.active + self.held
        return (lift.unsqueeze(-1) * self.direction).flatten(2)
