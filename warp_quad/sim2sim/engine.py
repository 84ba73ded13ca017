"""MujocoQuadruped: K episodes of the task in plain MuJoCo, stepped in lockstep, with the env's interface.

reset() -> (obs [K, 4, obs_dim], state [K, state_dim]); step(action) -> (obs, state, terminated, truncated, info)
with info["com_error"], ["com_target"], ["foot_contact"], ["leg_contact"], ["thigh_contact"], ["failed_legs"],
["rmp_choice"], like QuadrupedEnv.
Each world runs one episode and then stands still (first-episode evaluation needs no resets). reset() takes the
Newton env's own draws (sim2sim.initial_states), so both engines start the same episodes.

Only the physics is MuJoCo's: `decimation` mj_step calls per control step, the PD torques applied through
qfrc_applied. Everything else runs the env's own kernels on the CPU over the MuJoCo states (sim2sim.env_kernels):
the action layer (clip, scale, the chosen RMP's joint-target correction), the per-step dynamic joint error (the
env's seeded draws), the PD law with the episode's gain scales and joint-angle errors, the reward and
terminations, and the observations. The measurements (centre of mass, kinematic ground contacts) are the host's,
from MuJoCo's bodies and geoms, as the env's measurement kernel defines them. Per-episode randomisation (pose,
yaw, PD gains, static joint errors) comes from reset(); the model-parameter terms (friction, trunk mass and
centre-of-mass height) are not applied: all episodes share one MjModel.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from warp_quad.env.config import EnvConfig
from warp_quad.env.robot import default_joint_q, standing_base_height
from warp_quad.kernels.env.observations import observation_layouts
from warp_quad.sim2sim.env_kernels import EnvKernels
from warp_quad.sim2sim.initial_states import InitialStates
from warp_quad.sim2sim.measure import com_velocity_world, lowest_z, robot_com
from warp_quad.sim2sim.model import build_model, leg_geometry, robot_index

SPAWN_CLEARANCE = 0.02  # m, as the Newton env: feet settle instead of starting in penetration


def _yaw_rotation(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.zeros((len(yaw), 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    return rot


class MujocoQuadruped:
    num_agents = 4

    def __init__(self, cfg: EnvConfig, episodes: int):
        self.cfg, self.task = cfg, cfg.task
        self.num_envs = int(episodes)
        self.device = torch.device("cpu")
        obs_layout, state_layout = observation_layouts(self.task.failure_observed)
        self.obs_dim, self.state_dim = obs_layout.dim, state_layout.dim
        self.model = build_model(cfg.asset, cfg.sim)
        self.index = robot_index(self.model)
        self.geometry = leg_geometry(self.model)
        self.default_q = default_joint_q()
        self.standing_height = standing_base_height(self.geometry, self.default_q)
        self.control_dt = cfg.sim.dt * cfg.sim.decimation
        self.max_episode_length = max(1, int(round(self.task.episode_seconds / self.control_dt)))
        self.datas = [mujoco.MjData(self.model) for _ in range(self.num_envs)]
        self.com_offset = self._standing_com_offset()
        self.kernels = EnvKernels(self)
        self.rng = np.random.default_rng([cfg.seed, 271828])
        self.active = np.ones(self.num_envs, dtype=bool)

    @property
    def last_action(self) -> np.ndarray:
        """[K, 4, 3] the last actions, clipped (what the agents observe)."""
        return self.kernels.buffers.actuation.last_action.numpy()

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
            raise ValueError(
                f"initial states for {initial.root_position.shape[0]} episodes, the engine runs {self.num_envs}"
            )
        for w, data in enumerate(self.datas):
            mujoco.mj_resetData(self.model, data)
            data.qpos[self.index.root_qpos : self.index.root_qpos + 3] = initial.root_position[w]
            data.qpos[self.index.root_qpos + 3 : self.index.root_qpos + 7] = initial.root_quat_wxyz[w]
            data.qpos[self.index.joint_qpos.ravel()] = self.default_q.ravel()
            mujoco.mj_forward(self.model, data)
        self.kernels.start_episodes(initial)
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
            stiffness_scale=gains[0],
            damping_scale=gains[1],
            joint_static_error=self.rng.uniform(-error, error, size=(k, 4, 3)) if error else np.zeros((k, 4, 3)),
            **self._draw_failures(),
        )

    def _draw_failures(self) -> dict[str, np.ndarray]:
        """The reset kernel's failure distribution: a step uniform in the window, failure_count candidate legs."""
        task, k = self.task, self.num_envs
        legs = np.zeros((k, 4))
        if task.failure_mode == "none":
            return {"failure_step": np.zeros(k, dtype=np.int64), "failure_legs": legs}
        seconds = self.rng.uniform(*task.failure_window, size=k)
        candidates = np.flatnonzero(task.failure_candidate_mask)
        drawn = np.argsort(self.rng.uniform(size=(k, candidates.size)), axis=1)[:, : task.failure_count]
        legs[np.arange(k)[:, None], candidates[drawn]] = 1.0  # failure_count distinct candidates per world
        return {"failure_step": np.round(seconds / self.control_dt).astype(np.int64), "failure_legs": legs}

    # ------------------------------------------------------------------------------------------------ step

    def step(self, action):
        choice, offsets = self._parse(action)
        kernels, dofs = self.kernels, self.index.joint_dof.ravel()
        kernels.load_actions(choice, offsets)
        kernels.actuate()  # from the state the policy observed
        active = np.flatnonzero(self.active)
        for _ in range(self.cfg.sim.decimation):
            kernels.load_joints(*self._joint_state())
            torques = kernels.pd_torques()
            for w in active:
                self.datas[w].qfrc_applied[dofs] = torques[w, dofs]
                mujoco.mj_step(self.model, self.datas[w])
        for w in active:
            # mj_step leaves positions and velocities of bodies from before its last integration: recompute them
            mujoco.mj_kinematics(self.model, self.datas[w])
            mujoco.mj_comPos(self.model, self.datas[w])
            mujoco.mj_comVel(self.model, self.datas[w])
        measured = self._measure()
        kernels.load_state(*self._joint_state(), measured)
        kernels.end_step(frozen=~self.active)
        out = kernels.buffers.out
        terminated = out.terminated.numpy() & self.active
        truncated = out.truncated.numpy() & self.active
        self.active &= ~(terminated | truncated)
        obs, state = self._observe(measured, loaded=True)
        f32 = lambda array: torch.as_tensor(array.numpy().copy())  # noqa: E731
        info = {
            "com_error": f32(out.com_error),
            "com_target": f32(out.com_target),
            "foot_contact": f32(out.foot_contact_out),
            "leg_contact": f32(out.leg_contact_out),
            "thigh_contact": f32(out.thigh_contact_out),
            "failed_legs": f32(out.failed_legs_out),
            "rmp_choice": f32(kernels.buffers.actuation.applied_choice),
        }
        return obs, state, torch.as_tensor(terminated), torch.as_tensor(truncated), info

    def _joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        return np.stack([d.qpos for d in self.datas]), np.stack([d.qvel for d in self.datas])

    def _parse(self, action):
        choice = None
        if isinstance(action, (tuple, list)):
            choice, action = action
            choice = torch.as_tensor(choice).cpu().numpy()
        offsets = torch.as_tensor(action).detach().cpu().numpy().reshape(self.num_envs, 4, 3)
        return choice, offsets  # plain offsets keep each leg's last RMP choice, as in the env

    # ------------------------------------------------------------------------------------------------ measure

    def _measure(self) -> dict:
        k, index = self.num_envs, self.index
        out = {
            name: np.zeros(shape)
            for name, shape in (
                ("base_pos", (k, 3)),
                ("quat_wxyz", (k, 4)),
                ("lin_vel", (k, 3)),
                ("ang_vel", (k, 3)),
                ("com", (k, 3)),
                ("foot_contact", (k, 4)),
                ("leg_contact", (k, 4)),
                ("thigh_contact", (k, 4)),
                ("trunk_lowest", (k,)),
            )
        }
        out["quat_wxyz"][:, 0] = 1.0
        out["finite"] = np.ones(k, dtype=bool)
        height = self.task.contact_height
        for w, data in enumerate(self.datas):
            if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
                out["finite"][w] = False
                out["trunk_lowest"][w] = 1.0
                continue
            out["base_pos"][w] = data.xpos[index.base_body]
            out["quat_wxyz"][w] = data.xquat[index.base_body]
            out["lin_vel"][w], out["ang_vel"][w] = com_velocity_world(self.model, data, index.base_body)
            out["com"][w] = robot_com(data, index.base_body)
            leg_low = lowest_z(self.model, data, index.leg_geoms.ravel()).reshape(4, 3)
            out["foot_contact"][w] = leg_low[:, 2] < height
            out["leg_contact"][w] = leg_low.min(axis=1) < height
            out["thigh_contact"][w] = leg_low[:, 0] < height
            out["trunk_lowest"][w] = lowest_z(self.model, data, index.trunk_geoms).min()
        return out

    def _observe(self, measured: dict, loaded: bool = False):
        """(obs [K, 4, obs_dim], state [K, state_dim]): the env's observation kernel on the current states."""
        if not loaded:
            self.kernels.load_state(*self._joint_state(), measured)
        obs, state = self.kernels.observe()
        return torch.as_tensor(obs), torch.as_tensor(state)
