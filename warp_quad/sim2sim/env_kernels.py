"""The env's own control-step kernels over MuJoCo states, on the CPU: only the physics differs between the engines.

`EnvKernels` holds K worlds of the env's buffers (the per-world state structs, the step's outputs) and a mirror
of the MuJoCo states in the layout the kernels read: joint coordinates and velocities as MuJoCo's qpos / qvel
(the robot struct's strides and joint maps point into them), and the trunk's pose and twist as Newton's
body_q / body_qd of a one-body world. It quacks like a QuadrupedEnv where the env's action layer looks
(`env.actions.make_action_layer`), so the RMP layer, the joint targets, the PD law, the reward and terminations and
the observations are the env's kernels. The measurements stay on the host (sim2sim/measure.py, checked against the
env's kernel on the same state by tests/test_sim2sim.py): they read the physics engine's own bodies and geoms.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import warp as wp

from warp_quad.env.actions import make_action_layer
from warp_quad.env.buffers import EnvBuffers
from warp_quad.env.kernel_args import actuation_args, task_args
from warp_quad.kernels.env.actuation import advance_counter, joint_targets_from_offsets, pd_torques
from warp_quad.kernels.env.observations import compute_observations
from warp_quad.kernels.env.params import Robot
from warp_quad.kernels.env.rewards import REWARD_TERM_NAMES, rewards_and_terminations


def mirror_robot(index, nq: int, nv: int, default_q: np.ndarray) -> Robot:
    """The robot as the kernels index it, over MuJoCo's qpos / qvel and a one-body world (the trunk). The model
    arrays (masses, shapes) stay unset: only the measurement kernel reads them, and it does not run here."""
    r = Robot()
    r.coords_per_world, r.dofs_per_world = nq, nv
    r.bodies_per_world, r.base_body, r.shapes_per_world = 1, 0, 0
    r.root_coord, r.root_dof = index.root_qpos, index.root_dof
    r.leg_coord = wp.array(index.joint_qpos, dtype=int)
    r.leg_dof = wp.array(index.joint_dof, dtype=int)
    r.default_q = wp.array(default_q, dtype=float)
    return r


class EnvKernels:
    """For `engine` (a MujocoQuadruped: its config, task, model index maps, geometry and episode count)."""

    def __init__(self, engine):
        self.cfg, self.num_envs, self.geometry = engine.cfg, engine.num_envs, engine.geometry
        self.control_dt = engine.control_dt
        self.nq, self.nv = nq, nv = engine.model.nq, engine.model.nv
        num_worlds = self.num_envs
        self.wp_device = wp.get_device("cpu")
        with wp.ScopedDevice(self.wp_device):
            self.robot_args = mirror_robot(engine.index, nq, nv, engine.default_q)
            self.task_args = task_args(engine.task, self.cfg, self.control_dt, engine.max_episode_length)
            self.actuation_args = actuation_args(self.cfg)
            self.buffers = EnvBuffers.allocate(
                num_worlds, len(REWARD_TERM_NAMES), self.task_args.obs_dim, self.task_args.state_dim
            )
            self.state_0 = SimpleNamespace(  # what the action layer and the kernels read of the simulator
                joint_q=wp.zeros(num_worlds * nq, dtype=float),
                joint_qd=wp.zeros(num_worlds * nv, dtype=float),
                body_q=wp.zeros(num_worlds, dtype=wp.transform),
                body_qd=wp.zeros(num_worlds, dtype=wp.spatial_vector),
            )
            self.joint_f = wp.zeros(num_worlds * nv, dtype=float)
            self.action_layer = make_action_layer(self)
        self._obs_flat, self._state_flat = self.buffers.obs.flatten(), self.buffers.state.flatten()

    # ------------------------------------------------------------------------------------------------ host -> kernels

    def start_episodes(self, initial) -> None:
        """Every world at the start of an episode with the draws of `initial` (sim2sim.initial_states)."""
        e, a = self.buffers.episode, self.buffers.actuation
        for name in (
            "target_origin",
            "target_heading",
            "stiffness_scale",
            "damping_scale",
            "joint_static_error",
            "failure_legs",
        ):
            getattr(e, name).assign(getattr(initial, name).astype(np.float32))
        e.failure_step.assign(initial.failure_step.astype(np.int32))
        e.episode_step.zero_()
        e.episode_count.fill_(1)
        a.last_action.zero_()
        a.choice.zero_()
        self.buffers.step_counter.zero_()  # a fresh env's: the same dynamic joint errors as its first episode

    def load_actions(self, choice, offsets: np.ndarray) -> None:
        self.buffers.actuation.actions.assign(offsets.astype(np.float32))
        if choice is not None:
            self.buffers.actuation.choice.assign(np.asarray(choice, dtype=np.int32))

    def load_joints(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """[K, nq], [K, nv]: MuJoCo's joint state (the PD law reads these)."""
        self.state_0.joint_q.assign(qpos.ravel().astype(np.float32))
        self.state_0.joint_qd.assign(qvel.ravel().astype(np.float32))

    def load_state(self, qpos, qvel, measured: dict) -> None:
        """The joint state, the trunk's pose (Newton's x, y, z, qx, qy, qz, qw) and twist (linear, angular, world
        frame), and the host's measurements, after the physics of a step."""
        self.load_joints(qpos, qvel)
        quat_xyzw = np.concatenate([measured["quat_wxyz"][:, 1:], measured["quat_wxyz"][:, :1]], axis=1)
        self.state_0.body_q.assign(np.concatenate([measured["base_pos"], quat_xyzw], axis=1).astype(np.float32))
        twist = np.concatenate([measured["lin_vel"], measured["ang_vel"]], axis=1)
        self.state_0.body_qd.assign(twist.astype(np.float32))
        m = self.buffers.measured
        for name in ("com", "foot_contact", "leg_contact", "thigh_contact", "trunk_lowest"):
            getattr(m, name).assign(measured[name].astype(np.float32))
        m.diverged.assign(~measured["finite"])

    # ------------------------------------------------------------------------------------------------ the env's kernels

    def actuate(self) -> None:
        """The action layer (for `ours`: the choice override and the chosen RMPs) and the joint targets, from the
        state the policy observed."""
        b, n = self.buffers, self.num_envs
        with wp.ScopedDevice(self.wp_device):
            self.action_layer.apply()
            wp.launch(
                joint_targets_from_offsets,
                dim=(n, 4, 3),
                inputs=[
                    self.robot_args,
                    self.actuation_args,
                    self.action_layer.joint_correction,
                    b.step_counter,
                    b.episode,
                    b.actuation,
                    b.nonfinite_actions,
                ],
            )

    def pd_torques(self) -> np.ndarray:
        """[K, nv] joint torques of the PD law on the loaded joint state (0 outside the leg joints)."""
        wp.launch(
            pd_torques,
            dim=(self.num_envs, 4, 3),
            device=self.wp_device,
            inputs=[
                self.robot_args,
                self.actuation_args,
                self.state_0.joint_q,
                self.state_0.joint_qd,
                self.buffers.episode,
                self.buffers.actuation,
            ],
            outputs=[self.joint_f],
        )
        return self.joint_f.numpy().reshape(self.num_envs, self.nv)

    def end_step(self, frozen: np.ndarray) -> None:
        """Reward and terminations of the loaded state, the episode clock advanced except in `frozen` worlds."""
        b = self.buffers
        wp.launch(advance_counter, dim=1, inputs=[b.step_counter], device=self.wp_device)
        step = b.episode.episode_step.numpy()
        step[frozen] -= 1  # the kernel advances every world's clock: a finished episode's stays where it ended
        b.episode.episode_step.assign(step)
        b.out.diverged_resets.zero_()
        wp.launch(
            rewards_and_terminations,
            dim=self.num_envs,
            device=self.wp_device,
            inputs=[self.robot_args, self.task_args, self.state_0.body_q, b.measured, b.episode, b.out],
        )

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        """(obs [K, 4, obs_dim], state [K, state_dim]) of the loaded state."""
        b = self.buffers
        wp.launch(
            compute_observations,
            dim=self.num_envs,
            device=self.wp_device,
            inputs=[
                self.robot_args,
                self.task_args,
                self.state_0.joint_q,
                self.state_0.joint_qd,
                self.state_0.body_q,
                self.state_0.body_qd,
                b.measured,
                b.episode,
                b.actuation,
                b.all_worlds,
                0,
            ],
            outputs=[self._obs_flat, self._state_flat],
        )
        return b.obs.numpy().copy(), b.state.numpy().copy()
