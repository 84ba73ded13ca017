"""MujocoQuadruped: K episodes of the task in plain MuJoCo, stepped in lockstep, with the env's interface.

reset() -> (obs [K, 4, obs_dim], state [K, state_dim]); step(action) -> (obs, state, terminated, truncated, info)
with info["com_error"], ["com_target"], ["foot_contact"], ["leg_contact"], ["rmp_choice"], like QuadrupedEnv.
Each world runs one episode and then stands still (first-episode evaluation needs no resets). reset() takes the
Newton env's own draws (sim2sim.initial_states), so both engines start the same episodes.

What the host reimplements, step by step as the env's kernels do: the action layer (clip, scale, the chosen
RMP's joint-target correction through warp_quad.rmp.LegRMP on the CPU), the PD law with the per-episode gain
scale and joint-angle errors, `decimation` mj_step calls, the measurements (centre of mass, kinematic ground
contacts), the centre-of-mass target and the terminations. Per-episode randomisation (pose, yaw, PD gains,
static joint errors) comes from reset(); the per-step dynamic joint error is drawn here; the model-parameter
terms (friction, trunk mass and centre-of-mass height) are not applied: all episodes share one MjModel.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from warp_quad.env.config import EnvConfig
from warp_quad.env.robot import default_joint_q, standing_base_height
from warp_quad.env.tasks import make_task
from warp_quad.kernels.env.observations import OBS_DIM, OBS_LAYOUT, STATE_DIM, STATE_LAYOUT
from warp_quad.sim2sim.initial_states import InitialStates
from warp_quad.sim2sim.measure import com_velocity_world, lowest_z, robot_com
from warp_quad.sim2sim.model import build_model, leg_geometry, robot_index

SPAWN_CLEARANCE = 0.02  # m, as the Newton env: feet settle instead of starting in penetration
CHOICE_OVERRIDES = {"learned": None, "target": 0, "collision": 1}


def _yaw_rotation(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.zeros((len(yaw), 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    return rot


class MujocoQuadruped:
    num_agents = 4

    def __init__(self, cfg: EnvConfig, episodes: int):
        if cfg.action.choice not in CHOICE_OVERRIDES:
            raise ValueError(f"the mujoco engine supports action.choice {', '.join(CHOICE_OVERRIDES)}, "
                             f"not {cfg.action.choice!r}")
        self.cfg, self.task = cfg, make_task(cfg.task)
        self.num_envs = int(episodes)
        self.device = torch.device("cpu")
        self.obs_dim, self.state_dim = OBS_DIM, STATE_DIM
        self.model = build_model(cfg.asset, cfg.sim)
        self.index = robot_index(self.model)
        self.geometry = leg_geometry(self.model)
        self.default_q = default_joint_q().astype(np.float64)
        self.standing_height = standing_base_height(self.geometry, self.default_q)
        self.control_dt = cfg.sim.dt * cfg.sim.decimation
        self.max_episode_length = max(1, int(round(self.task.episode_seconds / self.control_dt)))
        self.datas = [mujoco.MjData(self.model) for _ in range(self.num_envs)]
        self.com_offset = self._standing_com_offset()
        self.rmp = None
        if cfg.action.mode == "ours":
            from warp_quad.rmp import LegRMP

            self.rmp = LegRMP(self.num_envs, self.geometry, dt=self.control_dt, device="cpu",
                              blend=cfg.action.rmp_composition == "blend", reg=cfg.action.resolve_lambda,
                              correction_scale=cfg.action.rmp_scale, correction_clip=cfg.action.rmp_clip, keep_qdd=False)
        self.rng = np.random.default_rng([cfg.seed, 271828])
        k = self.num_envs
        self.target_origin, self.target_heading = np.zeros((k, 3)), np.zeros((k, 3))
        self.kp_scale, self.kd_scale = np.ones(k), np.ones(k)
        self.static_error = np.zeros((k, 4, 3))
        self.last_action = np.zeros((k, 4, 3))
        self.last_choice = np.zeros((k, 4), dtype=np.int64)
        self.episode_step = np.zeros(k, dtype=np.int64)
        self.active = np.ones(k, dtype=bool)
        self.com = np.zeros((k, 3))

    # ------------------------------------------------------------------------------------------------ setup

    def _standing_com_offset(self) -> np.ndarray:
        data = self.datas[0]
        data.qpos[:] = 0.0
        data.qpos[self.index.root_qpos + 3] = 1.0
        data.qpos[self.index.joint_qpos.ravel()] = self.default_q.ravel()
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)
        return robot_com(data, self.index.base_body)

    def reset(self, initial: InitialStates | None = None):
        """Start every episode; with ``initial`` (the Newton env's draws) the same episodes as Newton's."""
        initial = initial if initial is not None else self._draw_initial_states()
        if initial.root_position.shape[0] != self.num_envs:
            raise ValueError(f"initial states for {initial.root_position.shape[0]} episodes, the engine runs {self.num_envs}")
        for w, data in enumerate(self.datas):
            mujoco.mj_resetData(self.model, data)
            data.qpos[self.index.root_qpos:self.index.root_qpos + 3] = initial.root_position[w]
            data.qpos[self.index.root_qpos + 3:self.index.root_qpos + 7] = initial.root_quat_wxyz[w]
            data.qpos[self.index.joint_qpos.ravel()] = self.default_q.ravel()
            mujoco.mj_forward(self.model, data)
        self.target_origin, self.target_heading = initial.target_origin.copy(), initial.target_heading.copy()
        self.kp_scale, self.kd_scale = initial.stiffness_scale.copy(), initial.damping_scale.copy()
        self.static_error = initial.joint_static_error.copy()
        self.last_action[:] = 0.0
        self.last_choice[:] = 0
        self.episode_step[:] = 0
        self.active[:] = True
        return self._observe(self._measure())

    def _draw_initial_states(self) -> InitialStates:
        """The env's reset distribution, drawn host-side (other numbers than Newton's draws, same ranges)."""
        r, k = self.cfg.randomization, self.num_envs
        on = r.enabled
        radius = (r.init_position_range if on and r.init_position else 0.0) * np.sqrt(self.rng.uniform(size=k))
        bearing = self.rng.uniform(0.0, 2.0 * np.pi, size=k)
        yaw = self.rng.uniform(*r.init_yaw_range, size=k) if on and r.init_yaw else np.zeros(k)
        gains = [self.rng.uniform(*r.gain_scale_range, size=k) if on and r.gains else np.ones(k) for _ in range(2)]
        error = r.joint_static_error if on and r.joint_bias else 0.0
        rot = _yaw_rotation(yaw)
        xy = np.stack([radius * np.cos(bearing), radius * np.sin(bearing), np.zeros(k)], axis=-1)
        com_xy = xy + np.einsum("kij,j->ki", rot, self.com_offset)
        return InitialStates(
            root_position=xy + [0.0, 0.0, self.standing_height + SPAWN_CLEARANCE],
            root_quat_wxyz=np.stack([np.cos(yaw / 2), np.zeros(k), np.zeros(k), np.sin(yaw / 2)], axis=-1),
            target_origin=np.stack([com_xy[:, 0], com_xy[:, 1], np.full(k, self.task.target_height)], axis=-1),
            target_heading=rot[:, :, 0],
            stiffness_scale=gains[0], damping_scale=gains[1],
            joint_static_error=self.rng.uniform(-error, error, size=(k, 4, 3)) if error else np.zeros((k, 4, 3)),
        )

    # ------------------------------------------------------------------------------------------------ step

    def com_target(self, steps: np.ndarray) -> np.ndarray:
        return self.target_origin + self.target_heading * (self.task.target_speed * self.control_dt * steps)[:, None]

    def step(self, action):
        choice, offsets = self._parse(action)
        sim, k = self.cfg.sim, self.num_envs
        a = np.clip(offsets, -sim.clip_actions, sim.clip_actions)
        self.last_action = a
        rmp_dq = np.zeros((k, 4, 3))
        if self.rmp is not None:
            override = CHOICE_OVERRIDES[self.cfg.action.choice]
            if override is not None:
                choice = np.full((k, 4), override)
            self.last_choice = choice.astype(np.int64)
            rmp_dq = self._rmp_correction(self.last_choice)
        target = self.default_q + sim.action_scale * a + rmp_dq  # [K, 4, 3]
        error = self.cfg.randomization.joint_dynamic_error if self.cfg.randomization.enabled and self.cfg.randomization.joint_bias else 0.0
        dynamic = self.rng.uniform(-error, error, size=(k, 4, 3)) if error else 0.0
        error_scale = 1.0 + self.static_error + dynamic
        q_adr, dof_adr = self.index.joint_qpos.ravel(), self.index.joint_dof.ravel()
        kp, kd = sim.stiffness * self.kp_scale, sim.damping * self.kd_scale
        for w in np.flatnonzero(self.active):
            data, target_w, scale_w = self.datas[w], target[w].ravel(), error_scale[w].ravel() if error else 1.0
            for _ in range(sim.decimation):
                q = data.qpos[q_adr] * scale_w
                tau = kp[w] * (target_w - q) - kd[w] * data.qvel[dof_adr]
                data.qfrc_applied[dof_adr] = np.clip(tau, -sim.effort_limit, sim.effort_limit)
                mujoco.mj_step(self.model, data)
            # mj_step leaves positions and velocities of bodies from before its last integration: recompute them
            mujoco.mj_kinematics(self.model, data)
            mujoco.mj_comPos(self.model, data)
            mujoco.mj_comVel(self.model, data)
        self.episode_step[self.active] += 1
        measured = self._measure()
        t = self.episode_step
        com_error = measured["com"] - self.com_target(t)
        penalised = self.task.penalised_mask.astype(bool)
        psi = np.arccos(np.clip(np.einsum("kij,j->ki", measured["rot"], np.asarray(self.task.posture_axis))[:, 2], -1, 1))
        fell = (measured["trunk_lowest"] < self.task.contact_height) | (measured["base_pos"][:, 2] < self.task.min_base_height)
        if self.task.max_tilt > 0.0:
            fell |= psi > self.task.max_tilt
        if getattr(self.task, "end_on_penalised_contact", False):
            fell |= (measured["leg_contact"][:, penalised]).any(axis=-1)
        fell |= ~measured["finite"]
        timed_out = (t >= self.max_episode_length) & ~fell
        terminated, truncated = fell & self.active, timed_out & self.active
        self.active &= ~(terminated | truncated)
        obs, state = self._observe(measured)
        info = {"com_error": torch.as_tensor(com_error, dtype=torch.float32),
                "com_target": torch.as_tensor(self.com_target(t), dtype=torch.float32),
                "foot_contact": torch.as_tensor(measured["foot_contact"], dtype=torch.float32),
                "leg_contact": torch.as_tensor(measured["leg_contact"], dtype=torch.float32),
                "rmp_choice": torch.as_tensor(self.last_choice, dtype=torch.int32)}
        return obs, state, torch.as_tensor(terminated), torch.as_tensor(truncated), info

    def _parse(self, action):
        choice = None
        if isinstance(action, (tuple, list)):
            choice, action = action
            choice = torch.as_tensor(choice).cpu().numpy()
        offsets = torch.as_tensor(action).detach().cpu().numpy().astype(np.float64).reshape(self.num_envs, 4, 3)
        if self.rmp is not None and choice is None:
            choice = self.last_choice  # plain offsets keep each leg's last RMP choice, as in the env
        return choice, offsets

    def _rmp_correction(self, choice: np.ndarray) -> np.ndarray:
        """The chosen RMP's joint-target correction per leg, from the state the policy observed."""
        q = np.stack([d.qpos[self.index.joint_qpos] for d in self.datas])
        qd = np.stack([d.qvel[self.index.joint_dof] for d in self.datas])
        base = np.stack([d.xpos[self.index.base_body] for d in self.datas])
        rot = np.stack([d.xmat[self.index.base_body].reshape(3, 3) for d in self.datas])
        to_trunk = lambda p: np.einsum("kji,kj->ki", rot, p - base)  # noqa: E731  R^T (p - x)
        f32 = lambda x: torch.as_tensor(x, dtype=torch.float32)  # noqa: E731
        dq = self.rmp(f32(q), f32(qd), f32(to_trunk(self.com)), f32(to_trunk(self.com_target(self.episode_step))),
                      torch.as_tensor(choice, dtype=torch.int32))
        return dq.numpy().astype(np.float64)

    # ------------------------------------------------------------------------------------------------ measure

    def _measure(self) -> dict:
        k, index = self.num_envs, self.index
        out = {name: np.zeros(shape) for name, shape in (
            ("base_pos", (k, 3)), ("rot", (k, 3, 3)), ("lin_vel", (k, 3)), ("ang_vel", (k, 3)), ("com", (k, 3)),
            ("q", (k, 4, 3)), ("qd", (k, 4, 3)), ("foot_contact", (k, 4)), ("leg_contact", (k, 4)),
            ("trunk_lowest", (k,)))}
        out["finite"] = np.ones(k, dtype=bool)
        height = self.task.contact_height
        for w, data in enumerate(self.datas):
            if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
                out["finite"][w] = False
                out["trunk_lowest"][w] = 1.0
                continue
            out["base_pos"][w] = data.xpos[index.base_body]
            out["rot"][w] = data.xmat[index.base_body].reshape(3, 3)
            out["lin_vel"][w], out["ang_vel"][w] = com_velocity_world(self.model, data, index.base_body)
            out["com"][w] = robot_com(data, index.base_body)
            out["q"][w], out["qd"][w] = data.qpos[index.joint_qpos], data.qvel[index.joint_dof]
            leg_low = lowest_z(self.model, data, index.leg_geoms.ravel()).reshape(4, 3)
            out["foot_contact"][w] = leg_low[:, 2] < height
            out["leg_contact"][w] = leg_low.min(axis=1) < height
            out["trunk_lowest"][w] = lowest_z(self.model, data, index.trunk_geoms).min()
        self.com = out["com"]
        return out

    def _observe(self, m: dict):
        """(obs [K, 4, obs_dim], state [K, state_dim]) assembled field by field in the env's declared layouts."""
        k = self.num_envs
        to_trunk = lambda v: np.einsum("kji,kj->ki", m["rot"], v)  # noqa: E731  R^T v, world -> trunk frame
        target = self.com_target(self.episode_step)
        trunk = {
            "projected_gravity": to_trunk(np.broadcast_to([0.0, 0.0, -1.0], (k, 3))),
            "linear_velocity": to_trunk(m["lin_vel"]),
            "angular_velocity": to_trunk(m["ang_vel"]),
            "com_to_target": to_trunk(target - m["com"]),
            "target_velocity": to_trunk(self.target_heading * self.task.target_speed),
            "trunk_height": m["base_pos"][:, 2:3],
            "posture_axis": to_trunk(np.broadcast_to(self.task.posture_axis, (k, 3))),
        }
        joint_pos = m["q"] - self.default_q
        penalised = np.broadcast_to(self.task.penalised_mask, (k, 4)).astype(np.float64)
        phase = (self.episode_step / self.max_episode_length)[:, None]
        per_leg = {  # [K, 4, width]
            "joint_pos": joint_pos, "joint_vel": m["qd"], "last_action": self.last_action,
            "last_choice": self.last_choice[..., None], "foot_contact": m["foot_contact"][..., None],
            "penalised": penalised[..., None], "leg_id": np.broadcast_to(np.eye(4), (k, 4, 4)),
            "phase": np.broadcast_to(phase[:, None], (k, 4, 1)),
        }
        all_legs = {name: value.reshape(k, -1) for name, value in per_leg.items() if name != "phase"}  # leg-major
        all_legs["phase"] = phase
        obs = _assemble(OBS_LAYOUT, {name: np.broadcast_to(v[:, None], (k, 4, v.shape[-1])) for name, v in trunk.items()}
                        | per_leg, (k, 4))
        state = _assemble(STATE_LAYOUT, trunk | all_legs, (k,))
        obs[~m["finite"]] = 0.0  # as the env: never hand non-finite numbers to the policy
        state[~m["finite"]] = 0.0
        return torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(state, dtype=torch.float32)


def _assemble(layout, values: dict, batch: tuple) -> np.ndarray:
    """Concatenate ``values`` in ``layout``'s field order, checking every field's width."""
    parts = []
    for name, width, _meaning in layout.fields:
        if name not in values:
            raise KeyError(f"the MuJoCo engine computes no value for the observation field {name!r}")
        value = np.asarray(values[name], dtype=np.float64)
        if value.shape != (*batch, width):
            raise ValueError(f"observation field {name!r}: the MuJoCo engine gives shape {value.shape}, "
                             f"the layout needs {(*batch, width)}")
        parts.append(value)
    return np.concatenate(parts, axis=-1)
