"""Settings of the sampling MPC planner, with defaults per device and the checks that stop bad ones early.

    cfg = for_device("cpu")                                   # tiny: works on 2 CPU cores
    cfg = apply_overrides(for_device("cuda:0"), ["samples=512", "horizon=25"])

docs/MPC.md says why each default is what it is.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

from warp_quad.utils.config import ConfigError
from warp_quad.utils.config import apply_overrides as _apply_overrides

UPDATES = ("mppi", "best", "rank")
# Host memory one planning world took on the CPU (RSS growth building 1,024 worlds, Newton + MuJoCo Warp + env
# buffers: ~143 KB), rounded up; the GPU holds the same arrays.
BYTES_PER_PLANNING_WORLD = 160_000
MEMORY_SHARE = 0.8  # of the free memory the planning worlds may take


@dataclass
class PlannerConfig:
    """Predictive sampling / MPPI over joint-offset knot sequences (one planner per evaluated robot)."""

    samples: int = 8
    """K: candidate sequences per robot and iteration, the nominal one included; each is one planning world."""
    horizon: int = 16
    """H: control steps each candidate is rolled out for."""
    knots: int = 3
    """Spline knots spread evenly over the horizon (linear interpolation between them)."""
    noise: float = 0.15
    """Standard deviation of the Gaussian knot noise, in action units (x action_scale 0.5 = rad)."""
    noise_decay: float = 0.5
    """Noise factor from one iteration to the next within a replan (annealing, as DIAL-MPC)."""
    iterations: int = 1
    """Sample-rollout-update rounds per replan."""
    update: str = "mppi"
    """'mppi': softmax-weighted mean of the candidates; 'best': the best candidate (predictive sampling); 'rank':
    log-rank weights over the better half (CMA-ES), blind to how far apart the returns are."""
    temperature: float = 0.5
    """MPPI temperature on returns normalised by their spread across one robot's candidates."""
    replan_every: int = 2
    """R: control steps between replans; the nominal sequence is shifted by R steps (warm start)."""
    action_limit: float = 1.0
    """Knots are clipped to +-this (action units)."""
    rmp: bool = False
    """Plan through the RMP layer: every leg runs the target RMP, the planner adds joint offsets on top."""
    max_planning_worlds: int = 16_384
    """Refuse to build more planning worlds than this (evaluated robots x samples)."""
    gait_weight: float = 0.0
    """Weight of the reference-gait term in the objective (warp_quad/mpc/gait.py); 0: the paper's reward alone."""
    gait_period: float = 0.5
    """[s] one cycle of the reference gait."""
    gait_height: float = 0.08
    """[m] peak foot height of a swing in the reference gait."""
    gait_tolerance: float = 0.05
    """[m] a foot this far off its reference height costs gait_weight per step."""
    height_weight: float = 0.0
    """Weight of the trunk-height term in the objective (warp_quad/kernels/env/stance.py); 0: no such term."""
    height_tolerance: float = 0.05
    """[m] a centre of mass this far below (or above) its target height costs height_weight per step."""
    support_weight: float = 0.0
    """Weight of the support-polygon term (warp_quad/kernels/env/support.py): the centre of mass should stay over
    the hull of the supporting feet on the ground; 0: no such term."""
    support_tolerance: float = 0.05
    """[m] a centre of mass this far outside the support polygon costs support_weight per step."""
    swing_lift: float = 0.0
    """[rad] hip flexion at mid-swing of the reference gait's joint-space stepping prior (the knee flexes twice
    that) under the planner's offsets (warp_quad/mpc/gait.py, SwingPrior); 0: no prior."""
    effort_weight: float = 0.0
    """Weight of the joint-offset term: effort_weight x the mean squared offset, per planned step; 0: none."""
    swing_stride: float = 0.0
    """Stride of the stepping prior as a share of the one that walks at the desired velocity (1: matched; hip
    flexion and abduction sweep the feet back in stance and forward in swing); 0: the prior steps in place."""
    stride_feedback: float = 1.0
    """[1/s] the stride's desired velocity: the target's velocity plus this x the planar distance to the target."""
    lean: float = 0.0
    """[m] the trunk leans this far away from the task's penalised legs over its supporting feet (every supporting
    foot is placed that far towards the penalised side, through the swing prior's joint-space map), so that the
    centre of mass moves into the smaller support polygon; 0: none. Needs a level trunk."""
    swing_share: float = 0.0
    """Share of the gait period each stepping leg swings (reference gait and swing prior); 0: the gait's own, one
    leg or pair in swing at any time (trot and two legs 1/2, three legs 1/3). Below that, all supporting legs are
    down between swings: a crawl that can shift its weight before the next foot lifts."""

    contact_weight: float = 1.0
    """The objective's penalised-contact term as a multiple of the task's weight (the paper's reward: 1). The
    evaluated robot's metrics do not depend on it; a heavier one makes the planner hold the penalised legs up."""

    fall_cost: float = 0.0
    """What a candidate pays in the objective on the step its episode would end in a fall (the reward's `fall`
    term at weight -fall_cost in the planning worlds; 0: the paper's reward, where a fall only forgoes the rest of
    the horizon's reward, a few tens over a short horizon). The evaluated robot's metrics do not depend on it."""

    def __post_init__(self):
        def integer_at_least(name, low):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ConfigError(f"mpc.{name} must be an integer >= {low}, got {value!r}")

        for name in ("samples", "horizon", "knots", "iterations", "replan_every", "max_planning_worlds"):
            integer_at_least(name, 1)
        if self.knots > self.horizon:
            raise ConfigError(
                f"mpc.knots={self.knots} exceeds mpc.horizon={self.horizon}; use at most one knot per step"
            )
        if self.replan_every > self.horizon:
            raise ConfigError(
                f"mpc.replan_every={self.replan_every} exceeds mpc.horizon={self.horizon}: "
                "the plan would run out before the next replan"
            )
        for name in (
            "noise",
            "temperature",
            "action_limit",
            "gait_period",
            "gait_height",
            "gait_tolerance",
            "height_tolerance",
            "support_tolerance",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise ConfigError(f"mpc.{name} must be a number > 0, got {value!r}")
        for name in (
            "gait_weight",
            "height_weight",
            "support_weight",
            "effort_weight",
            "swing_lift",
            "swing_stride",
            "stride_feedback",
            "lean",
            "contact_weight",
            "fall_cost",
        ):
            weight = getattr(self, name)
            if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not weight >= 0:
                raise ConfigError(f"mpc.{name} must be a number >= 0, got {weight!r}")
        share = self.swing_share
        if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0 <= share < 1:
            raise ConfigError(f"mpc.swing_share must be in [0, 1), got {share!r}")
        if not (isinstance(self.noise_decay, (int, float)) and 0 < self.noise_decay <= 1):
            raise ConfigError(f"mpc.noise_decay must be in (0, 1], got {self.noise_decay!r}")
        if self.update not in UPDATES:
            raise ConfigError(f"unknown mpc.update {self.update!r}; allowed: {', '.join(UPDATES)}")
        if not isinstance(self.rmp, bool):
            raise ConfigError(f"mpc.rmp must be true or false, got {self.rmp!r}")

    def env_steps_per_control_step(self) -> float:
        """Planning env-steps (one world, one control step) spent per evaluated robot and control step."""
        return self.samples * self.horizon * self.iterations / self.replan_every


def for_device(device: str) -> PlannerConfig:
    """Tiny on the CPU (64 env-steps per control step); DIAL-MPC scale on CUDA (K=256, H=25, two annealed rounds)."""
    if str(device).startswith("cuda"):
        # DIAL-MPC anneals 2048 samples x 25 steps per robot; 256 x 25 in two rounds every 4 control steps costs
        # 3,200 env-steps per robot and control step, so a batch of tens of robots runs in minutes on one GPU.
        return PlannerConfig(
            samples=256,
            horizon=25,
            knots=5,
            noise=0.2,
            noise_decay=0.5,
            iterations=2,
            replan_every=4,
            max_planning_worlds=131_072,
        )
    return PlannerConfig()


def check_task(cfg: PlannerConfig, posture_axis: str) -> None:
    """Settings that only some tasks can use: the stride prior reads the desired velocity in the trunk's x-y
    plane, which is the ground plane only for a level trunk (posture axis z)."""
    for name in ("swing_stride", "lean"):
        if getattr(cfg, name) > 0 and posture_axis != "z":
            raise ConfigError(
                f"mpc.{name} needs a task with a level trunk (posture axis z: walk4, walk3, fail1-*), "
                f"not posture axis {posture_axis!r}"
            )


def apply_overrides(cfg: PlannerConfig, overrides: list[str]) -> PlannerConfig:
    """`key=value` strings (the command line's --mpc) over ``cfg``; unknown keys list the known ones."""
    try:
        return _apply_overrides(cfg, list(overrides))
    except ConfigError as error:
        raise ConfigError(f"bad --mpc setting: {error}") from None


def free_memory_bytes(device: str) -> int:
    """Free memory of the device the planning worlds live on (a host query, made once before building them)."""
    if str(device).startswith("cuda"):
        import torch

        free, _total = torch.cuda.mem_get_info(torch.device(device))
        return int(free)
    return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def check_planning_budget(cfg: PlannerConfig, robots: int, device: str, free_bytes: int | None = None) -> int:
    """The number of planning worlds robots x samples, or a ConfigError if it exceeds the budget or the memory."""
    worlds = robots * cfg.samples
    if worlds > cfg.max_planning_worlds:
        raise ConfigError(
            f"MPC needs {robots} robots x {cfg.samples} samples = {worlds} planning worlds, more than "
            f"mpc.max_planning_worlds={cfg.max_planning_worlds}; lower --batch-size or mpc.samples"
        )
    need = worlds * (BYTES_PER_PLANNING_WORLD + cfg.horizon * 12 * 4)
    free = free_memory_bytes(device) if free_bytes is None else free_bytes
    if need > MEMORY_SHARE * free:
        raise ConfigError(
            f"MPC needs {worlds} planning worlds (~{need / 2**30:.1f} GiB) but {device} has "
            f"{free / 2**30:.1f} GiB free; lower --batch-size or mpc.samples"
        )
    return worlds


def to_record(cfg: PlannerConfig) -> dict:
    return dataclasses.asdict(cfg)
