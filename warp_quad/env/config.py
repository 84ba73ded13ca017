"""Dataclass configs for the simulation, the task, domain randomisation and the action layer.

Every config validates itself on construction and names the bad value and the allowed ones. They load, dump
and take overrides through the one config mechanism, `warp_quad.utils.config` (`from_dict`, `to_dict`,
`apply_overrides(cfg, ["sim.dt=0.004"])`), like the learner's configs.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from warp_quad.kernels.conventions import LEGS
from warp_quad.kernels.env.choice import CHOICE_MODES
from warp_quad.kernels.env.rewards import REWARD_TERMS
from warp_quad.utils.config import (
    ConfigError,  # noqa: F401  (re-exported: warp_quad.env.ConfigError)
    check_positive,
    check_positive_int,
    check_range_pair,
    from_dict,
    is_integer,
    is_number,
    require,
    to_dict,
)
from warp_quad.utils.devices import check_device

TASKS = ("walk4", "walk3", "walk2", "walk1", "fail1-lift", "fail1-limp")
FAILURE_MODES = ("none", "lift", "limp")
ACTION_MODES = ("ours", "offsets")
RMP_COMPOSITIONS = ("select", "blend")
POSTURE_AXES = ("z", "x")
POSTURE_AXIS_VECTORS = {"z": (0.0, 0.0, 1.0), "x": (1.0, 0.0, 0.0)}  # the trunk-frame axis of each posture_axis
MIN_SOLVER_TOLERANCE = 1e-6  # mujoco_warp io.put_model: opt.tolerance = max(opt.tolerance, 1e-6)


@dataclass
class SimConfig:
    """Physics and actuation."""

    dt: float = 0.005
    """Physics time step [s]."""
    decimation: int = 4
    """Physics steps per control step: 4 gives legged_gym's 50 Hz; 11 gives the paper's ~18 Hz."""
    stiffness: float = 85.0
    """PD stiffness [Nm/rad] (paper)."""
    damping: float = 2.0
    """PD damping [Nm s/rad] (paper)."""
    action_scale: float = 0.5
    """Joint-offset scale [rad per unit action] (paper, legged_gym)."""
    effort_limit: float = 80.0
    """Torque clip [Nm] (ANYdrive)."""
    clip_actions: float = 100.0
    """Actions are clipped to +-this before use (rsl_rl's default)."""
    self_collisions: bool = True
    """Leg-leg and shank-trunk contacts (base-thigh pairs are always excluded, as in MuJoCo Menagerie)."""
    njmax: int = 512
    """Constraint rows per world: the packaged asset's worst case is 444 (every contact of `nconmax` with its 3
    friction-cone rows, the joint limits and the equality); smaller values warn, and overflows are counted."""
    nconmax: int = 160
    """Contact points per world: the packaged asset's worst case (every candidate geom pair touching, as a fallen
    or tangled robot may) is 142; smaller values warn at construction, and overflows are counted per step."""
    solver_iterations: int = 10
    ls_iterations: int = 10
    solver_tolerance: float = 1e-6
    """A world's solve stops once its scaled cost improvement or gradient falls below this; MuJoCo's 1e-8 is meant
    for float64, and MuJoCo Warp's float32 solver raises anything lower to 1e-6, so lower values are refused."""
    ls_tolerance: float = 0.01
    """The line search stops once the directional derivative falls below this fraction of its start (MuJoCo's)."""
    cone: str = "elliptic"
    """MuJoCo friction cone; elliptic with a high impratio keeps feet from creeping (Menagerie, Isaac Lab on Newton)."""
    impratio: float = 100.0
    cuda_graph: bool = True
    """Capture the control step in a CUDA graph on cuda devices."""
    max_joint_velocity: float = 1000.0
    """A world with a body moving faster than this [m/s or rad/s] is treated as diverged and reset. Random
    policies legitimately reach ~120 rad/s on the light shanks (80 Nm, no motor speed limit), so it is set far above."""

    def __post_init__(self):
        check_positive("sim.dt", self.dt)
        require(
            is_integer(self.decimation) and self.decimation >= 1,
            f"sim.decimation must be an integer >= 1, got {self.decimation!r}",
        )
        require(self.cone in ("elliptic", "pyramidal"), f"unknown sim.cone {self.cone!r}; allowed: elliptic, pyramidal")
        for name in (
            "stiffness",
            "damping",
            "action_scale",
            "effort_limit",
            "clip_actions",
            "max_joint_velocity",
            "impratio",
            "solver_tolerance",
            "ls_tolerance",
        ):
            check_positive(f"sim.{name}", getattr(self, name))
        require(
            self.solver_tolerance >= MIN_SOLVER_TOLERANCE,
            f"sim.solver_tolerance must be >= {MIN_SOLVER_TOLERANCE:g} (MuJoCo Warp's float32 floor), "
            f"got {self.solver_tolerance!r}",
        )
        for name in ("njmax", "nconmax", "solver_iterations", "ls_iterations"):
            value = getattr(self, name)
            require(is_integer(value) and value >= 1, f"sim.{name} must be an integer >= 1, got {value!r}")


# Per-task defaults; docs/ENVIRONMENT.md ("Tasks") says why these numbers.
TASK_DEFAULTS: dict[str, dict[str, Any]] = {
    "walk4": dict(penalised_legs=(), target_height=0.45, target_speed=0.3, posture_axis="z", max_tilt=1.0),
    "walk3": dict(penalised_legs=("LF",), target_height=0.45, target_speed=0.2, posture_axis="z", max_tilt=1.0),
    "walk2": dict(penalised_legs=("LF", "RF"), target_height=0.75, target_speed=0.1, posture_axis="x", max_tilt=0.0),
    "walk1": dict(
        penalised_legs=("LF", "RF", "RH"), target_height=0.70, target_speed=0.05, posture_axis="x", max_tilt=0.0
    ),
    # a leg fails mid-episode (docs/FAILURES.md): walk4 until then, walk3's targets throughout
    "fail1-lift": dict(penalised_legs=(), target_height=0.45, target_speed=0.2, posture_axis="z", max_tilt=1.0),
    "fail1-limp": dict(penalised_legs=(), target_height=0.45, target_speed=0.2, posture_axis="z", max_tilt=1.0),
}
for _name, _defaults in TASK_DEFAULTS.items():
    _failure = _name.split("-")[1] if _name.startswith("fail") else "none"
    _defaults.update(failure_mode=_failure, failure_observed=_failure != "none")


@dataclass
class TaskConfig:
    """Which task, and its reward and termination. Fields left as None take the task's default. The env reads it as
    it is (`env.task`), and `env.kernel_args.task_args` fills the kernels' TaskParams from it."""

    name: str = "walk4"
    """One of walk4, walk3, walk2, walk1, fail1-lift, fail1-limp."""
    penalised_legs: tuple | None = None
    """Legs penalised for touching the ground (LF, RF, LH, RH)."""
    target_height: float | None = None
    """Height of the centre-of-mass target above the ground [m]."""
    target_speed: float | None = None
    """Speed of the centre-of-mass target along the robot's heading at reset [m/s]."""
    posture_axis: str | None = None
    """Trunk axis that should point along world z: 'z' (level trunk) or 'x' (upright on the hind legs)."""
    max_tilt: float | None = None
    """Episode ends when the posture axis tilts past this [rad] from world z; 0 disables the test."""
    episode_seconds: float = 20.0
    """Time limit [s]."""
    gap_decay: float = 0.999
    """gamma_r of the paper's reward: the gap term is weighted by gamma_r**t, t in control steps."""
    reward_weights: dict | None = None
    """Weight of each reward term by name (terms and defaults: docs/ENVIRONMENT.md, "Reward"); a term left out keeps
    its default. contact_penalty's weight is -w_c, the penalty per penalised leg touching the ground per step."""
    min_base_height: float = 0.25
    """Episode ends when the trunk origin drops below this [m]."""
    contact_height: float = 0.01
    """A shape counts as touching the ground when its lowest point is below this [m]."""
    end_on_penalised_contact: bool = False
    """End the episode as a fall when a penalised leg touches the ground (not in the paper, whose reward only
    penalises it: off by default)."""
    penalised_contact_grace_s: float = 0.0
    """With end_on_penalised_contact: the first seconds of an episode in which a penalised leg touching the ground
    does not end it (its penalty still counts). The robot starts on four feet, so walk1 ending at once never gets
    to rise onto its one leg."""
    end_on_thigh_contact: bool = False
    """End the episode as a fall when a thigh (its lower end the knee) touches the ground: a robot kneeling or lying
    on a leg it may use (walk1 with a heavier contact penalty rests on its LH thigh) stops there. Off by default."""
    failure_mode: str | None = None
    """A leg failure mid-episode: 'none'; 'lift' (from the failure on, the failed legs are penalised as walk3's LF
    is); 'limp' (their actuators give no torque: passive joints with `limp_damping` only)."""
    failure_window: tuple = (3.0, 15.0)
    """The failure time is drawn uniformly in this window [s into the episode], per world and episode."""
    failure_legs: tuple | None = None
    """Legs that may fail; None: every leg the task does not penalise. `failure_count` of them, drawn uniformly."""
    failure_count: int = 1
    """How many legs fail (at the same step): 1, or 2 for a walk4 -> walk2 failure."""
    failure_observed: bool | None = None
    """The policies see which legs have failed (a `failed_legs` field at the end of the observation and the critic
    state). Default: on for the failure tasks; off otherwise, so that a policy trained without it can be evaluated
    under failures with the observation it knows."""
    limp_damping: float = 1.0
    """Passive joint damping of a limp leg [Nm s/rad] (the asset's joints have none)."""

    def __post_init__(self):
        require(self.name in TASKS, f"unknown task {self.name!r}; allowed: {', '.join(TASKS)}")
        defaults = TASK_DEFAULTS[self.name]
        for key, value in defaults.items():
            if getattr(self, key) is None:
                setattr(self, key, value)
        self.penalised_legs = tuple(self.penalised_legs)
        bad = [leg for leg in self.penalised_legs if leg not in LEGS]
        require(not bad, f"unknown leg(s) {bad} in task.penalised_legs; allowed: {', '.join(LEGS)}")
        require(len(set(self.penalised_legs)) < len(LEGS), "task.penalised_legs cannot hold all four legs")
        require(self.posture_axis in POSTURE_AXES, f"unknown task.posture_axis {self.posture_axis!r}; allowed: z, x")
        check_positive("task.target_height", self.target_height)
        require(self.target_speed >= 0, f"task.target_speed must be >= 0, got {self.target_speed!r}")
        require(self.max_tilt >= 0, f"task.max_tilt must be >= 0, got {self.max_tilt!r}")
        check_positive("task.episode_seconds", self.episode_seconds)
        require(0 < self.gap_decay <= 1, f"task.gap_decay must be in (0, 1], got {self.gap_decay!r}")
        self.reward_weights = _reward_weights(self.reward_weights)
        check_positive("task.min_base_height", self.min_base_height)
        check_positive("task.contact_height", self.contact_height)
        require(
            isinstance(self.end_on_penalised_contact, bool),
            f"task.end_on_penalised_contact must be true or false, got {self.end_on_penalised_contact!r}",
        )
        require(
            isinstance(self.end_on_thigh_contact, bool),
            f"task.end_on_thigh_contact must be true or false, got {self.end_on_thigh_contact!r}",
        )
        require(
            is_number(self.penalised_contact_grace_s) and 0 <= self.penalised_contact_grace_s < self.episode_seconds,
            f"task.penalised_contact_grace_s must be in [0, task.episode_seconds={self.episode_seconds:g}), "
            f"got {self.penalised_contact_grace_s!r}",
        )
        self._check_failure()

    def _check_failure(self) -> None:
        require(
            self.failure_mode in FAILURE_MODES,
            f"unknown task.failure_mode {self.failure_mode!r}; allowed: {', '.join(FAILURE_MODES)}",
        )
        require(
            isinstance(self.failure_observed, bool),
            f"task.failure_observed must be true or false, got {self.failure_observed!r}",
        )
        check_range_pair("task.failure_window", self.failure_window, lo_bound=0.0)
        self.failure_window = tuple(float(t) for t in self.failure_window)
        if self.failure_legs is not None:
            self.failure_legs = tuple(self.failure_legs)
        if self.failure_mode == "none":  # the rest only matters when a leg fails
            return
        require(
            self.failure_window[1] < self.episode_seconds,
            f"task.failure_window {list(self.failure_window)} must end before the episode does "
            f"(task.episode_seconds={self.episode_seconds})",
        )
        if self.failure_legs is not None:
            bad = [leg for leg in self.failure_legs if leg not in LEGS]
            require(not bad, f"unknown leg(s) {bad} in task.failure_legs; allowed: {', '.join(LEGS)}")
            require(
                len(set(self.failure_legs)) == len(self.failure_legs) and self.failure_legs,
                f"task.failure_legs must name distinct legs, got {list(self.failure_legs)}",
            )
            taken = [leg for leg in self.failure_legs if leg in self.penalised_legs]
            require(not taken, f"task.failure_legs {taken} are penalised by the task from the start")
        candidates = self.failure_candidates
        require(
            is_integer(self.failure_count) and 1 <= self.failure_count <= len(candidates),
            f"task.failure_count must be an integer in [1, {len(candidates)}] (the legs that may fail: "
            f"{', '.join(candidates)}), got {self.failure_count!r}",
        )
        require(
            len(self.penalised_legs) + self.failure_count < len(LEGS),
            f"task.failure_count={self.failure_count} with {len(self.penalised_legs)} penalised leg(s) leaves the "
            "robot no leg to stand on",
        )
        require(
            is_number(self.limp_damping) and self.limp_damping >= 0,
            f"task.limp_damping must be >= 0, got {self.limp_damping!r}",
        )

    @property
    def failure_candidates(self) -> tuple:
        """The legs that may fail, LEGS order."""
        given = self.failure_legs if self.failure_legs is not None else LEGS
        return tuple(leg for leg in LEGS if leg in given and leg not in self.penalised_legs)

    @property
    def failure_candidate_mask(self) -> np.ndarray:
        """[4] float32, 1 for the legs that may fail, LEGS order."""
        return np.array([1.0 if leg in self.failure_candidates else 0.0 for leg in LEGS], dtype=np.float32)

    @property
    def penalised_mask(self) -> np.ndarray:
        """[4] float32, 1 for the penalised legs, in LEGS order."""
        return np.array([1.0 if leg in self.penalised_legs else 0.0 for leg in LEGS], dtype=np.float32)

    @property
    def posture_vector(self) -> tuple:
        """The trunk-frame axis that should point along world z (posture_axis as a vector)."""
        return POSTURE_AXIS_VECTORS[self.posture_axis]

    def override_base(self, update: dict) -> dict:
        """The dict `apply_overrides` merges `update` onto: a new task name drops the old task's defaults."""
        base = to_dict(self)
        if update.get("name", self.name) != self.name:
            for name in TASK_DEFAULTS[self.name]:
                base[name] = None
        return base


def _reward_weights(given: dict | None) -> dict:
    """All terms' weights in REWARD_TERMS order: the given ones over the defaults."""
    given = dict(given or {})
    names = [term.name for term in REWARD_TERMS]
    unknown = sorted(set(given) - set(names))
    require(not unknown, f"unknown reward term(s) {unknown} in task.reward_weights; known: {', '.join(names)}")
    for name, value in given.items():
        require(
            isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value),
            f"task.reward_weights.{name} must be a finite number, got {value!r}",
        )
    return {term.name: float(given.get(term.name, term.weight)) for term in REWARD_TERMS}


@dataclass
class RandomizationConfig:
    """Domain randomisation with the paper's ranges; each term can be switched off on its own."""

    enabled: bool = True
    """Master switch (QuadrupedEnv(randomize=False) turns it off)."""
    init_position: bool = True
    init_position_range: float = 0.6
    """Initial horizontal offset radius [m] (paper: 0-60 cm)."""
    init_yaw: bool = True
    init_yaw_range: tuple = (0.0, 2.0 * math.pi)
    """Initial heading [rad] (paper: 0-2 pi)."""
    joint_bias: bool = True
    joint_static_error: float = 0.08
    """Relative static error of the joint position the actuator sees (paper: +-0.08)."""
    joint_dynamic_error: float = 0.05
    """Relative per-step error of the joint position the actuator sees (paper: +-0.05)."""
    friction: bool = True
    friction_error: float = 0.05
    """Relative friction error (paper: +-0.05)."""
    gains: bool = True
    gain_scale_range: tuple = (0.5, 1.5)
    """PD stiffness and damping scale (paper: 0.5-1.5)."""
    mass: bool = True
    mass_error: float = 0.015
    """Relative trunk mass error (the paper's +-1.5 with no unit, read as +-1.5 %)."""
    com_height: bool = True
    com_height_error: float = 0.005
    """Trunk centre-of-mass height offset [m] (paper: +-0.5 cm)."""

    def __post_init__(self):
        require(
            self.init_position_range >= 0,
            f"randomization.init_position_range must be >= 0, got {self.init_position_range!r}",
        )
        check_range_pair("randomization.init_yaw_range", self.init_yaw_range)
        check_range_pair("randomization.gain_scale_range", self.gain_scale_range, lo_bound=0.0)
        self.init_yaw_range = tuple(self.init_yaw_range)
        self.gain_scale_range = tuple(self.gain_scale_range)
        for name in ("joint_static_error", "joint_dynamic_error", "friction_error", "mass_error", "com_height_error"):
            value = getattr(self, name)
            require(0 <= value < 1, f"randomization.{name} must be in [0, 1), got {value!r}")


@dataclass
class ActionConfig:
    """How the policy's actions reach the joints."""

    mode: str = "offsets"
    """'offsets': per-leg joint offsets only (mappo, ppo); 'ours': RMP choice + joint offsets."""
    rmp_composition: str = "select"
    """'select': the discrete action picks the leaf; 'blend': both leaves summed by their metrics (RMPflow)."""
    rmp_scale: float = 1.0
    """Scale of the RMP joint-target correction dq = qd dt + qdd dt^2 / 2."""
    rmp_clip: float = 0.5
    """Clip of the RMP correction per joint [rad]."""
    resolve_lambda: float = 1e-3
    """Regularisation lambda of the RMPflow resolve (M + lambda I)^-1 f, in metric units (absolute)."""
    choice: str = "learned"
    """RMP each leg runs (mode 'ours', composition 'select'): 'learned' (the policy's discrete action), or an
    ablation that overrides it on the device: 'target', 'collision', or 'random' (a fair coin per leg and step)."""

    def __post_init__(self):
        require(self.mode in ACTION_MODES, f"unknown action.mode {self.mode!r}; allowed: {', '.join(ACTION_MODES)}")
        require(
            self.rmp_composition in RMP_COMPOSITIONS,
            f"unknown action.rmp_composition {self.rmp_composition!r}; allowed: {', '.join(RMP_COMPOSITIONS)}",
        )
        require(
            self.choice in CHOICE_MODES, f"unknown action.choice {self.choice!r}; allowed: {', '.join(CHOICE_MODES)}"
        )
        require(
            self.choice == "learned" or self.rmp_composition == "select",
            f"action.choice={self.choice!r} overrides the selected RMP; it needs action.rmp_composition='select'",
        )
        require(self.rmp_scale >= 0, f"action.rmp_scale must be >= 0, got {self.rmp_scale!r}")
        check_positive("action.rmp_clip", self.rmp_clip)
        check_positive("action.resolve_lambda", self.resolve_lambda)


def default_asset_path() -> Path:
    """The packaged ANYmal C description (repository checkout or installed wheel)."""
    repo = Path(__file__).resolve().parents[2] / "assets" / "anymal_c.xml"  # warp_quad/env/config.py -> the checkout
    if repo.exists():
        return repo
    from importlib import resources

    return Path(str(resources.files("warp_quad.assets").joinpath("anymal_c.xml")))


@dataclass
class EnvConfig:
    """Everything QuadrupedEnv needs."""

    num_envs: int = 16
    """Number of parallel worlds."""
    device: str = "cpu"
    """'cpu' or 'cuda:N'."""
    seed: int = 0
    world_offset: int = 0
    """Global index of this env's first world, for batched evaluation (randomisation is keyed by world index)."""
    asset: str = ""
    """Path of the MJCF asset; empty means the packaged ANYmal C."""
    task: TaskConfig = field(default_factory=TaskConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    action: ActionConfig = field(default_factory=ActionConfig)

    def __post_init__(self):
        check_positive_int("num_envs", self.num_envs)
        # the seed feeds numpy's SeedSequence (non-negative) and Warp's 32-bit kernel RNG
        require(
            is_integer(self.seed) and 0 <= self.seed < 2**31,
            f"seed must be an integer in [0, 2**31), got {self.seed!r}",
        )
        for name, cls in (
            ("task", TaskConfig),
            ("sim", SimConfig),
            ("randomization", RandomizationConfig),
            ("action", ActionConfig),
        ):
            setattr(self, name, _as_config(name, cls, getattr(self, name)))
        require(
            is_integer(self.world_offset) and self.world_offset >= 0,
            f"world_offset must be a non-negative integer, got {self.world_offset!r}",
        )
        self.device = check_device(self.device)
        if not self.asset:
            self.asset = str(default_asset_path())
        require(
            os.path.isfile(self.asset),
            f"asset file not found: {self.asset!r} (expected an MJCF file, e.g. {default_asset_path()})",
        )


def _as_config(name: str, cls: type, value):
    """A section given as its dataclass or as a mapping of its fields (QuadrupedEnv(sim={...})); a task also by name."""
    if isinstance(value, cls):
        return value
    if isinstance(value, dict):
        return from_dict(cls, value, where=name)
    if cls is TaskConfig and isinstance(value, str):
        return TaskConfig(name=value)
    raise TypeError(
        f"{name} must be an instance of {cls.__name__} or a mapping of its fields, got {type(value).__name__} {value!r}"
    )
