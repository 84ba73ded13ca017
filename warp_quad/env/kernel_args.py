"""The structs the env kernels take (`warp_quad.kernels.env.params`), filled from the configs (the task's from its
TaskConfig) and the model once per environment (and again by `set_world_offset`, outside any captured step)."""

from __future__ import annotations

import newton
import numpy as np
import warp as wp

from warp_quad.env.config import EnvConfig, TaskConfig
from warp_quad.env.robot import RobotLayout
from warp_quad.kernels.env.observations import observation_layouts
from warp_quad.kernels.env.params import ActuationParams, Robot, TaskParams
from warp_quad.kernels.env.resets import ResetParams

SPAWN_CLEARANCE = 0.02  # m above the standing height, so feet settle instead of starting in penetration


def robot_args(layout: RobotLayout, model: newton.Model, default_q: np.ndarray) -> Robot:
    r = Robot()
    r.coords_per_world = layout.coords_per_world
    r.dofs_per_world = layout.dofs_per_world
    r.bodies_per_world = layout.bodies_per_world
    r.shapes_per_world = layout.shapes_per_world
    r.root_coord = layout.root_coord
    r.root_dof = layout.root_dof
    r.base_body = layout.base_body
    r.leg_coord = wp.array(layout.joint_coord, dtype=int)
    r.leg_dof = wp.array(layout.joint_dof, dtype=int)
    r.leg_shapes = wp.array(layout.leg_shapes, dtype=int)
    r.trunk_shapes = wp.array(layout.trunk_shapes, dtype=int)
    r.default_q = wp.array(default_q, dtype=float)
    r.body_mass = model.body_mass
    r.body_com = model.body_com
    r.shape_body = model.shape_body
    r.shape_transform = model.shape_transform
    r.shape_type = model.shape_type
    r.shape_scale = model.shape_scale
    return r


def task_args(task: TaskConfig, cfg: EnvConfig, control_dt: float, max_episode_steps: int) -> TaskParams:
    t = TaskParams()
    t.penalised = wp.vec4(*task.penalised_mask.tolist())
    t.posture_axis = wp.vec3(*task.posture_vector)
    t.target_speed = task.target_speed
    t.gap_decay = task.gap_decay
    t.contact_height = task.contact_height
    t.min_base_height = task.min_base_height
    t.max_tilt = task.max_tilt
    t.end_on_penalised_contact = int(task.end_on_penalised_contact)
    t.contact_grace_steps = round(task.penalised_contact_grace_s / control_dt)
    t.end_on_thigh_contact = int(task.end_on_thigh_contact)
    t.control_dt = control_dt
    t.max_episode_steps = max_episode_steps
    t.max_body_speed = cfg.sim.max_joint_velocity
    t.reward_weights = wp.array(list(task.reward_weights.values()), dtype=float)
    t.failure_lift = int(task.failure_mode == "lift")
    obs_layout, state_layout = observation_layouts(task.failure_observed)
    t.obs_dim, t.state_dim = obs_layout.dim, state_layout.dim
    return t


def actuation_args(cfg: EnvConfig) -> ActuationParams:
    sim, r = cfg.sim, cfg.randomization
    a = ActuationParams()
    a.action_scale = sim.action_scale
    a.clip_actions = sim.clip_actions
    a.stiffness = sim.stiffness
    a.damping = sim.damping
    a.effort_limit = sim.effort_limit
    a.joint_dynamic_error = r.joint_dynamic_error if r.enabled and r.joint_bias else 0.0
    a.seed = cfg.seed
    a.world_offset = cfg.world_offset
    a.limp = int(cfg.task.failure_mode == "limp")
    a.limp_damping = cfg.task.limp_damping
    return a


def reset_args(cfg: EnvConfig, task: TaskConfig, standing_height: float, com_offset: np.ndarray) -> ResetParams:
    r = cfg.randomization
    on = r.enabled
    p = ResetParams()
    p.seed = cfg.seed
    p.world_offset = cfg.world_offset
    p.spawn_height = standing_height + SPAWN_CLEARANCE
    p.position_radius = r.init_position_range if on and r.init_position else 0.0
    p.yaw_low, p.yaw_high = r.init_yaw_range
    p.randomize_yaw = int(on and r.init_yaw)
    p.gain_low, p.gain_high = r.gain_scale_range
    p.randomize_gains = int(on and r.gains)
    p.joint_static_error = r.joint_static_error if on and r.joint_bias else 0.0
    p.target_height = task.target_height
    p.com_offset = wp.vec3(*com_offset.tolist())
    p.failure_count = task.failure_count if task.failure_mode != "none" else 0
    p.failure_candidates = wp.vec4(*task.failure_candidate_mask.tolist())
    p.failure_start, p.failure_end = task.failure_window
    p.control_dt = cfg.sim.dt * cfg.sim.decimation
    return p
