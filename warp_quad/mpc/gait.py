"""The MPC's reference gait (`warp_quad/kernels/env/gait.py`): which legs step, in which order, from the task.

The task's supporting legs (those it does not penalise) share the gait: four legs trot (diagonal pairs half a
cycle apart, half the cycle in stance), three step one at a time (a third of a cycle apart, two thirds in stance),
two alternate. One supporting leg cannot step without hopping, so walk1 gets no reference.
"""

from __future__ import annotations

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
