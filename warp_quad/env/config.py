"""Dataclass configs for the simulation, the task, domain randomisation and the action layer.

Every config validates itself on construction and names the bad value and the allowed ones. Configs load
from YAML (`load_yaml`), take command-line style overrides (`apply_overrides(cfg, ["sim.dt=0.004"])`) and
dump back to plain dicts (`to_dict`), so a run's resolved config can be written next to its results.
"""

from __future__ import annotations

import dataclasses
import math
import os
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

TASKS = ("walk4", "walk3", "walk2", "walk1")
LEGS = ("LF", "RF", "LH", "RH")
ACTION_MODES = ("ours", "offsets")
RMP_COMPOSITIONS = ("select", "blend")
CHOICE_MODES = ("learned", "target", "collision", "random")
POSTURE_AXES = ("z", "x")


class ConfigError(ValueError):
    """A configuration value is out of range or unknown."""


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def _positive(name: str, value: float) -> None:
    _require(isinstance(value, (int, float)) and math.isfinite(value) and value > 0, f"{name} must be > 0, got {value!r}")


def _range_pair(name: str, value, lo_bound: float | None = None) -> None:
    _require(
        isinstance(value, (tuple, list)) and len(value) == 2 and all(isinstance(v, (int, float)) for v in value),
        f"{name} must be a pair [low, high], got {value!r}",
    )
    _require(value[0] <= value[1], f"{name} must have low <= high, got {list(value)}")
    if lo_bound is not None:
        _require(value[0] >= lo_bound, f"{name} must be >= {lo_bound}, got {list(value)}")


def validate_device(device: str) -> str:
    """Accept 'cpu', 'cuda' or 'cuda:N' with N an existing CUDA device; return the canonical name."""
    if not isinstance(device, str):
        raise ConfigError(f"device must be a string such as 'cpu' or 'cuda:0', got {device!r}")
    if device == "cpu":
        return device
    if device == "cuda" or (device.startswith("cuda:") and device[5:].isdigit()):
        import warp as wp

        cuda = [d.alias for d in wp.get_cuda_devices()]
        name = "cuda:0" if device == "cuda" else device
        if name not in cuda:
            allowed = ", ".join(["cpu", *cuda])
            raise ConfigError(f"unknown device {device!r}: this machine has {allowed}")
        return name
    raise ConfigError(f"unknown device {device!r}: use 'cpu' or 'cuda:N'")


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
    njmax: int = 128
    """Constraint rows per world (MuJoCo Warp raises smaller values to what the model needs)."""
    nconmax: int = 32
    """Contact points per world."""
    solver_iterations: int = 10
    ls_iterations: int = 10
    cone: str = "elliptic"
    """MuJoCo friction cone; elliptic with a high impratio keeps feet from creeping (Menagerie, Isaac Lab on Newton)."""
    impratio: float = 100.0
    cuda_graph: bool = True
    """Capture the control step in a CUDA graph on cuda devices."""
    max_joint_velocity: float = 1000.0
    """A world with a body moving faster than this [m/s or rad/s] is treated as diverged and reset. Random
    policies legitimately reach ~120 rad/s on the light shanks (80 Nm, no motor speed limit), so it is set far above."""

    def __post_init__(self):
        _positive("sim.dt", self.dt)
        _require(isinstance(self.decimation, int) and self.decimation >= 1, f"sim.decimation must be an integer >= 1, got {self.decimation!r}")
        _require(self.cone in ("elliptic", "pyramidal"), f"unknown sim.cone {self.cone!r}; allowed: elliptic, pyramidal")
        for name in ("stiffness", "damping", "action_scale", "effort_limit", "clip_actions", "max_joint_velocity", "impratio"):
            _positive(f"sim.{name}", getattr(self, name))
        for name in ("njmax", "nconmax", "solver_iterations", "ls_iterations"):
            value = getattr(self, name)
            _require(isinstance(value, int) and value >= 1, f"sim.{name} must be an integer >= 1, got {value!r}")


# Per-task defaults, see docs/TASKS.md for why these numbers.
TASK_DEFAULTS: dict[str, dict[str, Any]] = {
    "walk4": dict(penalised_legs=(), target_height=0.45, target_speed=0.3, posture_axis="z", max_tilt=1.0),
    "walk3": dict(penalised_legs=("LF",), target_height=0.45, target_speed=0.2, posture_axis="z", max_tilt=1.0),
    "walk2": dict(penalised_legs=("LF", "RF"), target_height=0.75, target_speed=0.1, posture_axis="x", max_tilt=0.0),
    "walk1": dict(penalised_legs=("LF", "RF", "RH"), target_height=0.70, target_speed=0.05, posture_axis="x", max_tilt=0.0),
}


@dataclass
class TaskConfig:
    """Which task, and its reward and termination. Fields left as None take the task's default."""

    name: str = "walk4"
    """One of walk4, walk3, walk2, walk1."""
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
    contact_weight: float = 1.0
    """w_c: penalty per penalised leg touching the ground, per step."""
    min_base_height: float = 0.25
    """Episode ends when the trunk origin drops below this [m]."""
    contact_height: float = 0.01
    """A shape counts as touching the ground when its lowest point is below this [m]."""
    end_on_penalised_contact: bool = False
    """End the episode as a fall when a penalised leg touches the ground (not in the paper, whose reward only
    penalises it: off by default)."""

    def __post_init__(self):
        _require(self.name in TASKS, f"unknown task {self.name!r}; allowed: {', '.join(TASKS)}")
        defaults = TASK_DEFAULTS[self.name]
        for key, value in defaults.items():
            if getattr(self, key) is None:
                setattr(self, key, value)
        self.penalised_legs = tuple(self.penalised_legs)
        bad = [leg for leg in self.penalised_legs if leg not in LEGS]
        _require(not bad, f"unknown leg(s) {bad} in task.penalised_legs; allowed: {', '.join(LEGS)}")
        _require(len(set(self.penalised_legs)) < len(LEGS), "task.penalised_legs cannot hold all four legs")
        _require(self.posture_axis in POSTURE_AXES, f"unknown task.posture_axis {self.posture_axis!r}; allowed: z, x")
        _positive("task.target_height", self.target_height)
        _require(self.target_speed >= 0, f"task.target_speed must be >= 0, got {self.target_speed!r}")
        _require(self.max_tilt >= 0, f"task.max_tilt must be >= 0, got {self.max_tilt!r}")
        _positive("task.episode_seconds", self.episode_seconds)
        _require(0 < self.gap_decay <= 1, f"task.gap_decay must be in (0, 1], got {self.gap_decay!r}")
        _require(self.contact_weight >= 0, f"task.contact_weight must be >= 0, got {self.contact_weight!r}")
        _positive("task.min_base_height", self.min_base_height)
        _positive("task.contact_height", self.contact_height)
        _require(isinstance(self.end_on_penalised_contact, bool),
                 f"task.end_on_penalised_contact must be true or false, got {self.end_on_penalised_contact!r}")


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
        _require(self.init_position_range >= 0, f"randomization.init_position_range must be >= 0, got {self.init_position_range!r}")
        _range_pair("randomization.init_yaw_range", self.init_yaw_range)
        _range_pair("randomization.gain_scale_range", self.gain_scale_range, lo_bound=0.0)
        self.init_yaw_range = tuple(self.init_yaw_range)
        self.gain_scale_range = tuple(self.gain_scale_range)
        for name in ("joint_static_error", "joint_dynamic_error", "friction_error", "mass_error", "com_height_error"):
            value = getattr(self, name)
            _require(0 <= value < 1, f"randomization.{name} must be in [0, 1), got {value!r}")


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
        _require(self.mode in ACTION_MODES, f"unknown action.mode {self.mode!r}; allowed: {', '.join(ACTION_MODES)}")
        _require(self.rmp_composition in RMP_COMPOSITIONS, f"unknown action.rmp_composition {self.rmp_composition!r}; allowed: {', '.join(RMP_COMPOSITIONS)}")
        _require(self.choice in CHOICE_MODES, f"unknown action.choice {self.choice!r}; allowed: {', '.join(CHOICE_MODES)}")
        _require(self.choice == "learned" or self.rmp_composition == "select",
                 f"action.choice={self.choice!r} overrides the selected RMP; it needs action.rmp_composition='select'")
        _require(self.rmp_scale >= 0, f"action.rmp_scale must be >= 0, got {self.rmp_scale!r}")
        _positive("action.rmp_clip", self.rmp_clip)
        _positive("action.resolve_lambda", self.resolve_lambda)


def default_asset_path() -> Path:
    """The packaged ANYmal C description (repository checkout or installed wheel)."""
    repo = Path(__file__).resolve().parent.parent / "assets" / "anymal_c.xml"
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
        _require(isinstance(self.num_envs, int) and not isinstance(self.num_envs, bool) and self.num_envs >= 1,
                 f"num_envs must be a positive integer, got {self.num_envs!r}")
        _require(isinstance(self.seed, int), f"seed must be an integer, got {self.seed!r}")
        _require(isinstance(self.world_offset, int) and self.world_offset >= 0,
                 f"world_offset must be a non-negative integer, got {self.world_offset!r}")
        self.device = validate_device(self.device)
        if not self.asset:
            self.asset = str(default_asset_path())
        _require(os.path.isfile(self.asset), f"asset file not found: {self.asset!r} (expected an MJCF file, e.g. {default_asset_path()})")


# ---------------------------------------------------------------------------------------------------------------
# dicts, YAML and overrides


def to_dict(cfg) -> dict:
    """Plain nested dict of a config dataclass (tuples become lists, for YAML)."""

    def plain(value):
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, (tuple, list)):
            return [plain(v) for v in value]
        return value

    return plain(cfg)


def from_dict(cls, data: dict | None):
    """Build a config dataclass from a nested dict; unknown keys are errors that list the known ones."""
    data = dict(data or {})
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} for {cls.__name__}; known: {', '.join(sorted(names))}")
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        value = data[f.name]
        sub = hints[f.name]
        if dataclasses.is_dataclass(sub):
            if isinstance(value, sub):
                kwargs[f.name] = value
            else:
                if not isinstance(value, dict):
                    raise ConfigError(f"{cls.__name__}.{f.name} must be a mapping, got {value!r}")
                kwargs[f.name] = from_dict(sub, value)
        else:
            kwargs[f.name] = tuple(value) if isinstance(value, list) else value
    return cls(**kwargs)


def load_yaml(path: str | os.PathLike) -> dict:
    """Read a YAML mapping, with errors that name the file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ConfigError(f"config file {str(path)!r} is not valid YAML: {err}") from err
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(path)!r} must hold a mapping at the top level, got {type(data).__name__}")
    return data


def parse_overrides(overrides: list[str]) -> dict:
    """['sim.dt=0.004', 'task.name=walk2'] -> nested dict; values are parsed as YAML scalars or lists."""
    nested: dict = {}
    for item in overrides:
        if "=" not in item or item.startswith("="):
            raise ConfigError(f"override {item!r} must look like key.sub=value")
        key, raw = item.split("=", 1)
        try:
            value = yaml.safe_load(raw) if raw != "" else ""
        except yaml.YAMLError as err:
            raise ConfigError(f"override {item!r}: cannot parse value: {err}") from err
        node = nested
        parts = key.strip().split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {item!r} conflicts with another override of {part!r}")
        node[parts[-1]] = value
    return nested


def merge(base: dict, update: dict) -> dict:
    """Recursive dict merge; `update` wins."""
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def apply_overrides(cfg, overrides: list[str] | dict):
    """A new config of the same class with command-line style overrides (or a nested dict) applied and validated.

    Changing `task.name` also drops the old task's defaults (height, speed, legs...) unless they are overridden too.
    """
    update = parse_overrides(overrides) if isinstance(overrides, list) else overrides
    base = to_dict(cfg)
    _retarget_task(base, update)
    return from_dict(type(cfg), merge(base, update))


def _retarget_task(base: dict, update: dict) -> None:
    for key, value in update.items():
        if not isinstance(value, dict) or not isinstance(base.get(key), dict):
            continue
        if key == "task" and "name" in value and value["name"] != base[key].get("name"):
            for field_name in TASK_DEFAULTS[TASKS[0]]:
                if field_name not in value:
                    base[key][field_name] = None
        else:
            _retarget_task(base[key], value)


def save_yaml(data: dict, path: str | os.PathLike) -> None:
    """Write a dict as YAML atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(yaml.safe_dump(data, sort_keys=False))
    os.replace(tmp, path)
