"""QuadrupedEnv: N ANYmal C worlds in Newton (SolverMuJoCo), with observations, rewards and resets as Warp kernels.

    env = QuadrupedEnv(task="walk4", num_envs=8, device="cpu", seed=0, randomize=False)
    obs, state = env.reset()                                   # [N, 4, obs_dim], [N, state_dim]
    obs, state, reward, terminated, truncated, info = env.step(torch.zeros(8, 4, 3))

Every tensor returned is a torch view of a Warp buffer allocated once: the same storage every step (clone what
you keep). Worlds that end are reset inside `step`; `info["terminal_obs"]` / `info["terminal_state"]` hold their
last observation before the reset, for bootstrapping time-outs. On CUDA the whole control step (actions, RMPs,
`decimation` physics steps, measurements, rewards, masked resets) is one captured graph.
"""

from __future__ import annotations

import contextlib
import dataclasses
from typing import Callable

import numpy as np
import torch
import warp as wp

import newton
from newton.solvers import SolverMuJoCo

from warp_quad.env.actions import ActionLayer, make_action_layer
from warp_quad.env.config import EnvConfig, RandomizationConfig, TaskConfig
from warp_quad.kernels.env.actuation import advance_counter, joint_targets_from_offsets, pd_torques
from warp_quad.kernels.env.measurements import measure_worlds
from warp_quad.kernels.env.observations import OBS_DIM, STATE_DIM, compute_observations
from warp_quad.kernels.env.resets import ResetParams, reset_worlds
from warp_quad.kernels.env.rewards import rewards_and_terminations
from warp_quad.env.robot import LEGS, RobotLayout, default_joint_q, load_robot_builder, standing_base_height
from warp_quad.env.tasks import make_task
from warp_quad.utils.warp_log import quiet_warp_module_log

GROUND_FRICTION = 0.5
SPAWN_CLEARANCE = 0.02  # m above the standing height, so feet settle instead of starting in penetration


def quiet_iteration_warnings(solver: SolverMuJoCo) -> None:
    """Hitting the solver's iteration caps is expected in RL-sized solves; capacity overflows still warn."""
    import mujoco_warp as mjw

    opt = solver.mjw_model.opt
    opt.warn_overflow = int(opt.warn_overflow) & ~int(mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS)


def quat_rotate_np(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v [..., 3] by quaternions q [..., 4] (x, y, z, w), numpy."""
    xyz, w = q[..., :3], q[..., 3:4]
    t = 2.0 * np.cross(xyz, v)
    return v + w * t + np.cross(xyz, t)


class QuadrupedEnv:
    """Batched ANYmal C environment over `num_envs` Newton worlds. See the module docstring."""

    num_agents = 4
    agent_names = LEGS
    choice_names = ("target", "collision")  # RMP chosen by the discrete action of `ours`

    def __init__(self, config: EnvConfig | None = None, *, task: str | TaskConfig | None = None, num_envs: int | None = None,
                 device: str | None = None, seed: int | None = None, randomize: bool | None = None, **config_fields):
        self.cfg = self._resolve_config(config, task, num_envs, device, seed, randomize, config_fields)
        quiet_warp_module_log()
        cfg = self.cfg
        self.task = make_task(cfg.task)
        self.num_envs = cfg.num_envs
        self.device = torch.device(cfg.device)
        self.wp_device = wp.get_device(cfg.device)
        self.obs_dim = OBS_DIM
        self.state_dim = STATE_DIM
        self.control_dt = cfg.sim.dt * cfg.sim.decimation
        self.max_episode_length = max(1, int(round(self.task.episode_seconds / self.control_dt)))

        with wp.ScopedDevice(self.wp_device):
            self._build_model()
            self._allocate_buffers()
            self.action_layer: ActionLayer = make_action_layer(self)
            self._phases = self.control_step_phases()
            self._graph = None
            self._use_graph = self.wp_device.is_cuda and cfg.sim.cuda_graph

    # ------------------------------------------------------------------------------------------------ setup

    @staticmethod
    def _resolve_config(config, task, num_envs, device, seed, randomize, config_fields) -> EnvConfig:
        if config is None:
            cfg = EnvConfig(**config_fields)
        elif not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig, got {type(config).__name__}")
        elif config_fields:
            raise TypeError(f"pass either an EnvConfig or keyword fields, not both (got {sorted(config_fields)})")
        else:
            cfg = config
        changes = {}
        if task is not None:
            changes["task"] = task  # a name, a mapping of TaskConfig fields or a TaskConfig (EnvConfig converts)
        if num_envs is not None:
            changes["num_envs"] = num_envs
        if device is not None:
            changes["device"] = device
        if seed is not None:
            changes["seed"] = seed
        if randomize is not None:
            changes["randomization"] = dataclasses.replace(cfg.randomization, enabled=bool(randomize))
        return dataclasses.replace(cfg, **changes) if changes else cfg

    def _build_model(self):
        cfg = self.cfg
        robot = load_robot_builder(cfg.asset, self_collisions=cfg.sim.self_collisions)
        builder = newton.ModelBuilder()
        SolverMuJoCo.register_custom_attributes(builder)
        builder.replicate(robot, cfg.num_envs)
        # MuJoCo uses the larger friction of a contact pair: keep the ground below the robot's so that the robot's
        # (randomised) friction is the one that acts
        ground = newton.ModelBuilder.ShapeConfig(mu=GROUND_FRICTION)
        builder.add_ground_plane(cfg=ground)
        self.model = builder.finalize(device=self.wp_device)
        self.layout = RobotLayout(self.model)
        self.geometry = self.layout.leg_geometry(self.model)
        self.default_q = default_joint_q()
        self.standing_height = standing_base_height(self.geometry, self.default_q)
        self.com_offset = self._standing_com_offset()
        self.model_randomization = self._randomize_model(cfg.randomization)
        self.solver = SolverMuJoCo(
            self.model,
            njmax=cfg.sim.njmax,
            nconmax=cfg.sim.nconmax,
            iterations=cfg.sim.solver_iterations,
            ls_iterations=cfg.sim.ls_iterations,
            cone=cfg.sim.cone,
            impratio=cfg.sim.impratio,
        )
        quiet_iteration_warnings(self.solver)
        self.state_0 = self.model.state()
        self.state_1 = self.model.state()
        self.control = self.model.control()

    def _standing_com_offset(self) -> np.ndarray:
        """Robot centre of mass in the trunk frame, standing pose, computed with Newton's own FK on world 0."""
        L = self.layout
        q = self.model.joint_q.numpy()
        q[L.root_coord : L.root_coord + 7] = [0, 0, 0, 0, 0, 0, 1]
        q[L.joint_coord.ravel()] = self.default_q.ravel()
        body_q = wp.zeros(self.model.body_count, dtype=wp.transform)
        fk_state = type("FKState", (), {})()
        fk_state.body_q = body_q
        fk_state.body_qd = wp.zeros(self.model.body_count, dtype=wp.spatial_vector)
        newton.eval_fk(self.model, wp.array(q, dtype=float), self.model.joint_qd, fk_state)
        X = body_q.numpy()[: L.bodies_per_world]
        mass = self.model.body_mass.numpy()[: L.bodies_per_world]
        com_local = self.model.body_com.numpy()[: L.bodies_per_world]
        points = X[:, :3] + quat_rotate_np(X[:, 3:], com_local)
        return (mass[:, None] * np.array(points)).sum(0) / mass.sum()

    def _randomize_model(self, r: RandomizationConfig) -> dict:
        """Per-world model parameters (trunk mass and COM height, friction), drawn on the host.

        Changing model parameters needs the host, so it happens at construction and in `set_world_offset`, never
        inside a step; per-episode terms (pose, PD gains, joint errors) are drawn by the reset kernel on the device.
        Draws are keyed by (seed, global world index), so a world gets the same parameters in any batch size.
        """
        n, L, m = self.num_envs, self.layout, self.model
        if not hasattr(self, "_nominal"):
            self._nominal = {k: getattr(m, k).numpy().copy() for k in
                             ("body_mass", "body_inertia", "body_inv_mass", "body_inv_inertia", "body_com", "shape_material_mu")}
        nominal = self._nominal
        draws = np.stack([np.random.default_rng([self.cfg.seed, 7_777, self.cfg.world_offset + w]).uniform(-1.0, 1.0, 3)
                          for w in range(n)])  # [N, 3]: mass, com height, friction
        on = r.enabled
        mass_scale = 1.0 + (r.mass_error * draws[:, 0] if on and r.mass else 0.0) * np.ones(n)
        com_dz = (r.com_height_error * draws[:, 1] if on and r.com_height else 0.0) * np.ones(n)
        mu_scale = 1.0 + (r.friction_error * draws[:, 2] if on and r.friction else 0.0) * np.ones(n)
        base = np.arange(n) * L.bodies_per_world + L.base_body
        values = {k: v.copy() for k, v in nominal.items()}
        values["body_mass"][base] *= mass_scale
        values["body_inertia"][base] *= mass_scale[:, None, None]
        values["body_inv_mass"][base] /= mass_scale
        values["body_inv_inertia"][base] /= mass_scale[:, None, None]
        values["body_com"][base, 2] += com_dz
        world = m.shape_world.numpy()
        robot_shapes = world >= 0
        values["shape_material_mu"][robot_shapes] *= mu_scale[world[robot_shapes]]
        for key, value in values.items():
            getattr(m, key).assign(value)
        return {"trunk_mass_scale": mass_scale, "trunk_com_dz": com_dz, "friction_scale": mu_scale}

    def set_world_offset(self, offset: int) -> None:
        """Make these worlds stand for worlds offset..offset+N-1 of a larger batch (batched evaluation).

        Redraws the model parameters and restarts the per-world random streams, so the next `reset` gives every
        world the same randomisation it would get in one environment of all the worlds. Host work: not in a rollout.
        """
        if not isinstance(offset, int) or offset < 0:
            raise ValueError(f"world offset must be a non-negative integer, got {offset!r}")
        self.cfg = dataclasses.replace(self.cfg, world_offset=offset)
        self.model_randomization = self._randomize_model(self.cfg.randomization)
        self.solver.notify_model_changed(newton.ModelFlags.BODY_INERTIAL_PROPERTIES | newton.ModelFlags.SHAPE_PROPERTIES)
        self._reset_params = self._make_reset_params()
        self.wp["episode_count"].zero_()
        self.wp["step_counter"].zero_()
        self._graph = None  # the reset parameters are baked into the captured launches

    def _allocate_buffers(self):
        n, task = self.num_envs, self.task
        f32 = lambda *shape: wp.zeros(shape, dtype=float)  # noqa: E731
        self.wp = wp_bufs = {
            "actions": f32(n, 4, 3),
            "choice": wp.zeros((n, 4), dtype=int),
            "applied_choice": wp.zeros((n, 4), dtype=int),
            "rmp_dq": wp.zeros((n, 4), dtype=wp.vec3),
            "joint_target": f32(n, 4, 3),
            "last_action": f32(n, 4, 3),
            "joint_static_error": f32(n, 4, 3),
            "joint_error_scale": wp.ones((n, 4, 3), dtype=float),
            "stiffness_scale": wp.ones(n, dtype=float),
            "damping_scale": wp.ones(n, dtype=float),
            "com": wp.zeros(n, dtype=wp.vec3),
            "com_vel": wp.zeros(n, dtype=wp.vec3),
            "foot_contact": f32(n, 4),
            "leg_contact": f32(n, 4),
            "trunk_lowest": f32(n),
            "diverged": wp.zeros(n, dtype=bool),
            "target_origin": wp.zeros(n, dtype=wp.vec3),
            "target_heading": wp.zeros(n, dtype=wp.vec3),
            "episode_step": wp.zeros(n, dtype=int),
            "episode_count": wp.zeros(n, dtype=int),
            "step_counter": wp.zeros(1, dtype=int),
            "obs": f32(n, 4, OBS_DIM),
            "state": f32(n, STATE_DIM),
            "terminal_obs": f32(n, 4, OBS_DIM),
            "terminal_state": f32(n, STATE_DIM),
            "reward": f32(n, 4),
            "gap_term": f32(n),
            "angle_term": f32(n),
            "contact_term": f32(n),
            "com_error": wp.zeros(n, dtype=wp.vec3),
            "com_target": wp.zeros(n, dtype=wp.vec3),
            "foot_contact_out": f32(n, 4),
            "leg_contact_out": f32(n, 4),
            "terminated": wp.zeros(n, dtype=bool),
            "truncated": wp.zeros(n, dtype=bool),
            "episode_length": wp.zeros(n, dtype=int),
            "diverged_count": wp.zeros(1, dtype=int),
        }
        # Newton's solver reset takes a mask over worlds plus one entry for global entities (always False here).
        self._done_mask = wp.zeros(n + 1, dtype=bool)
        all_worlds = np.ones(n + 1, dtype=bool)
        all_worlds[-1] = False
        self._all_worlds_mask = wp.array(all_worlds, dtype=bool)
        wp_bufs["done"] = self._done_mask[:n]
        wp_bufs["all_worlds"] = self._all_worlds_mask[:n]
        self._default_q_wp = wp.array(self.default_q, dtype=float)
        self._leg_coord = wp.array(self.layout.joint_coord, dtype=int)
        self._leg_dof = wp.array(self.layout.joint_dof, dtype=int)
        self._leg_shapes = wp.array(self.layout.leg_shapes, dtype=int)
        self._trunk_shapes = wp.array(self.layout.trunk_shapes, dtype=int)
        self._penalised = wp.array(task.penalised_mask, dtype=float)
        self._posture_axis = wp.vec3(*task.posture_axis)
        self._reset_params = self._make_reset_params()
        self._obs_flat = wp_bufs["obs"].flatten()  # the observation kernel writes through flat views
        self._state_flat = wp_bufs["state"].flatten()

        t = {k: wp.to_torch(v) for k, v in wp_bufs.items()}
        self.torch = t
        self.obs, self.state = t["obs"], t["state"]
        self.reward = t["reward"]
        self.terminated, self.truncated = t["terminated"], t["truncated"]
        self.info = {
            "reward_terms": {"gap": t["gap_term"], "angle": t["angle_term"], "contact_penalty": t["contact_term"]},
            "com_error": t["com_error"],
            "com_target": t["com_target"],
            "foot_contact": t["foot_contact_out"],
            "leg_contact": t["leg_contact_out"],
            "rmp_choice": t["applied_choice"],
            "episode_length": t["episode_length"],
            "terminal_obs": t["terminal_obs"],
            "terminal_state": t["terminal_state"],
            "diverged": t["diverged"],
            "nan_resets": t["diverged_count"],
        }

    def _make_reset_params(self) -> ResetParams:
        r, task = self.cfg.randomization, self.task
        on = r.enabled
        p = ResetParams()
        p.seed = self.cfg.seed
        p.world_offset = self.cfg.world_offset
        p.spawn_height = self.standing_height + SPAWN_CLEARANCE
        p.position_radius = r.init_position_range if on and r.init_position else 0.0
        p.yaw_low, p.yaw_high = r.init_yaw_range
        p.randomize_yaw = int(on and r.init_yaw)
        p.gain_low, p.gain_high = r.gain_scale_range
        p.randomize_gains = int(on and r.gains)
        p.joint_static_error = r.joint_static_error if on and r.joint_bias else 0.0
        p.target_height = task.target_height
        p.com_offset = wp.vec3(*self.com_offset.tolist())
        return p

    # ------------------------------------------------------------------------------------------------ API

    def reset(self):
        """Reset every world; returns (obs [N, 4, obs_dim], state [N, state_dim])."""
        with self.ordered_with_torch():
            self._reset_masked(self.wp["all_worlds"], self._all_worlds_mask)
            self.wp["diverged"].zero_()
            self._observe(mask=self.wp["all_worlds"], only_masked=False)
        return self.obs, self.state

    def step(self, actions):
        """Advance one control step. `actions`: [N, 4, 3] or [N, 12] joint offsets, or (choice [N, 4], offsets [N, 4, 3]).

        Plain offsets are always valid; in an `ours` environment they keep each leg's last RMP choice.
        """
        self.load_actions(actions)
        with self.ordered_with_torch():
            if self._use_graph:
                if self._graph is None:
                    self._capture()
                wp.capture_launch(self._graph)
            else:
                self._control_step()
        return self.obs, self.state, self.reward, self.terminated, self.truncated, self.info

    def load_actions(self, actions) -> None:
        """Check `actions` (the formats of `step`) and copy them into the env's action buffers (a device copy)."""
        choice, offsets = self._parse_actions(actions)
        self.torch["actions"].copy_(offsets)
        if choice is not None:
            self.torch["choice"].copy_(choice)

    def set_joint_state(self, joint_q, joint_qd=None) -> None:
        """Overwrite the simulated joint coordinates [N, coords_per_world] (and velocities) from the host.

        For tests and tools that need hand-set states; body poses follow by forward kinematics.
        """
        L = self.layout
        q = np.asarray(joint_q, dtype=np.float32).reshape(self.num_envs, L.coords_per_world)
        self.state_0.joint_q.assign(q.ravel())
        if joint_qd is not None:
            qd = np.asarray(joint_qd, dtype=np.float32).reshape(self.num_envs, L.dofs_per_world)
            self.state_0.joint_qd.assign(qd.ravel())
        with wp.ScopedDevice(self.wp_device):
            newton.eval_fk(self.model, self.state_0.joint_q, self.state_0.joint_qd, self.state_0)

    def score_current_state(self):
        """Reward and termination of the current state as if a control step had just ended, without physics or resets.

        Advances the episode clock by one step, like `step`. Returns (reward, terminated, truncated, info).
        """
        with self.ordered_with_torch():
            self.wp["diverged_count"].zero_()
            self._measure(mask=self.wp["all_worlds"], only_masked=False)
            self._rewards()
            self._observe(mask=self.wp["all_worlds"], only_masked=False, measure=False)
        return self.reward, self.terminated, self.truncated, self.info

    def get_state(self) -> dict:
        """A host snapshot of everything that decides the next steps (for bit-exact checkpoint resume)."""
        snapshot = {f"buffer/{k}": v.numpy().copy() for k, v in self.wp.items() if k not in ("done", "all_worlds")}
        for name in ("joint_q", "joint_qd", "body_q", "body_qd"):
            snapshot[f"sim/{name}"] = getattr(self.state_0, name).numpy().copy()
        snapshot["sim/joint_f"] = self.control.joint_f.numpy().copy()
        snapshot["solver/qacc_warmstart"] = self.solver.mjw_data.qacc_warmstart.numpy().copy()
        snapshot["done_mask"] = self._done_mask.numpy().copy()
        return snapshot

    def set_state(self, snapshot: dict) -> None:
        """Restore a `get_state` snapshot taken from an environment with the same config."""
        targets = {f"buffer/{k}": v for k, v in self.wp.items() if k not in ("done", "all_worlds")}
        targets.update({f"sim/{n}": getattr(self.state_0, n) for n in ("joint_q", "joint_qd", "body_q", "body_qd")})
        targets["sim/joint_f"] = self.control.joint_f
        targets["solver/qacc_warmstart"] = self.solver.mjw_data.qacc_warmstart
        targets["done_mask"] = self._done_mask
        missing = sorted(set(targets) - set(snapshot))
        if missing:
            raise ValueError(f"environment snapshot lacks {missing}")
        for key, array in targets.items():
            value = np.asarray(snapshot[key])
            if value.shape != tuple(array.numpy().shape):
                raise ValueError(f"environment snapshot {key} has shape {value.shape}, this env needs {array.shape}")
            array.assign(value)

    # ------------------------------------------------------------------------------------------------ internals

    @contextlib.contextmanager
    def ordered_with_torch(self):
        """Run Warp work after what torch queued before, and let torch's later work wait for it (events, no sync)."""
        with wp.ScopedDevice(self.wp_device):
            if not self.wp_device.is_cuda:
                yield
                return
            torch_stream = self._warp_view_of_torch_stream()
            warp_stream = wp.get_stream(self.wp_device)
            warp_stream.wait_stream(torch_stream)
            yield
            torch_stream.wait_stream(warp_stream)

    def _warp_view_of_torch_stream(self):
        current = torch.cuda.current_stream(self.device)
        if getattr(self, "_torch_stream", (None, None))[0] != current.cuda_stream:
            self._torch_stream = (current.cuda_stream, wp.stream_from_torch(current))
        return self._torch_stream[1]

    def _parse_actions(self, actions):
        n = self.num_envs
        choice = None
        if isinstance(actions, (tuple, list)):
            if len(actions) != 2:
                raise ValueError(f"hybrid actions must be (choice [N, 4], offsets [N, 4, 3]); got {len(actions)} items")
            choice, actions = actions
            if not self.action_layer.uses_choice:
                raise ValueError("this environment was built with action.mode='offsets'; build it with action.mode='ours' "
                                 "to pass (choice, offsets) actions")
            choice = torch.as_tensor(choice, device=self.device)
            if choice.shape != (n, 4) or choice.dtype.is_floating_point:
                raise ValueError(f"RMP choice must be an integer tensor of shape ({n}, 4), got {tuple(choice.shape)} {choice.dtype}")
        actions = torch.as_tensor(actions, device=self.device)
        if not actions.dtype.is_floating_point:
            raise ValueError(f"joint-offset actions must be floating point, got {actions.dtype}")
        if actions.shape == (n, 12):
            actions = actions.view(n, 4, 3)
        if actions.shape != (n, 4, 3):
            raise ValueError(f"joint-offset actions must have shape ({n}, 4, 3) or ({n}, 12), got {tuple(actions.shape)}")
        return choice, actions

    def _capture(self):
        # warm up: compile every kernel and let the solver allocate its lazy buffers outside the capture
        self._control_step()
        with wp.ScopedCapture(device=self.wp_device) as capture:
            self._control_step()
        self._graph = capture.graph

    def control_step_phases(self) -> list[tuple[str, Callable[[], None]]]:
        """The control step as (phase name, launch function) pairs in the order `step` runs them (captured on CUDA).

        Names: rmp, joint targets, pd, physics (once per substep each), measurements, rewards, observations, resets.
        `bench profile` times them one by one; run in order after `load_actions`, they are one `step` without the graph.
        """
        phases = [("rmp", self.action_layer.apply), ("joint targets", self._joint_targets)]
        for _ in range(self.cfg.sim.decimation):
            phases += [("pd", self._pd_torques), ("physics", self._physics_substep)]
        phases += [("physics", self._end_substeps), ("measurements", self._measure_all), ("rewards", self._rewards),
                   ("observations", self._observe_all), ("resets", self._reset_done)]
        return phases

    def _control_step(self):
        for _name, launch in self._phases:
            launch()

    def _joint_targets(self):
        w, cfg = self.wp, self.cfg
        wp.launch(
            joint_targets_from_offsets,
            dim=(self.num_envs, 4, 3),
            inputs=[w["actions"], w["rmp_dq"], self._default_q_wp, cfg.sim.action_scale, cfg.sim.clip_actions, cfg.seed,
                    cfg.world_offset, w["step_counter"], w["joint_static_error"],
                    cfg.randomization.joint_dynamic_error if cfg.randomization.enabled and cfg.randomization.joint_bias else 0.0],
            outputs=[w["joint_target"], w["last_action"], w["joint_error_scale"]],
        )

    def _pd_torques(self):
        w, cfg, L = self.wp, self.cfg, self.layout
        wp.launch(
            pd_torques,
            dim=(self.num_envs, 4, 3),
            inputs=[self.state_0.joint_q, self.state_0.joint_qd, self._leg_coord, self._leg_dof, L.coords_per_world,
                    L.dofs_per_world, w["joint_target"], w["joint_error_scale"], cfg.sim.stiffness, cfg.sim.damping,
                    w["stiffness_scale"], w["damping_scale"], cfg.sim.effort_limit],
            outputs=[self.control.joint_f],
        )

    def _physics_substep(self):
        self.solver.step(self.state_0, self.state_1, self.control, None, self.cfg.sim.dt)
        self.state_0, self.state_1 = self.state_1, self.state_0

    def _end_substeps(self):
        if self.cfg.sim.decimation % 2:
            # keep state_0 the same buffer every step, so a captured graph replays on fixed memory
            self.state_1.assign(self.state_0)
            self.state_0, self.state_1 = self.state_1, self.state_0
        wp.launch(advance_counter, dim=1, inputs=[self.wp["step_counter"]])

    def _measure_all(self):
        self.wp["diverged_count"].zero_()
        self._measure(mask=self.wp["all_worlds"], only_masked=False)

    def _observe_all(self):
        w = self.wp
        self._observe(mask=w["all_worlds"], only_masked=False, measure=False)
        wp.copy(w["terminal_obs"], w["obs"])
        wp.copy(w["terminal_state"], w["state"])

    def _reset_done(self):
        self._reset_masked(self.wp["done"], self._done_mask)
        self._observe(mask=self.wp["done"], only_masked=True)

    def _measure(self, mask, only_masked: bool):
        w, L, m = self.wp, self.layout, self.model
        wp.launch(
            measure_worlds,
            dim=self.num_envs,
            inputs=[self.state_0.body_q, self.state_0.body_qd, m.body_mass, m.body_com, L.bodies_per_world, m.shape_body,
                    m.shape_transform, m.shape_type, m.shape_scale, L.shapes_per_world, self._leg_shapes, self._trunk_shapes,
                    self.task.contact_height, self.cfg.sim.max_joint_velocity, mask, int(only_masked)],
            outputs=[w["com"], w["com_vel"], w["foot_contact"], w["leg_contact"], w["trunk_lowest"], w["diverged"]],
        )

    def _rewards(self):
        w, L, task = self.wp, self.layout, self.task
        wp.launch(
            rewards_and_terminations,
            dim=self.num_envs,
            inputs=[self.state_0.body_q, L.bodies_per_world, L.base_body, w["com"], w["leg_contact"], w["foot_contact"],
                    w["trunk_lowest"], w["diverged"], w["target_origin"], w["target_heading"], task.target_speed,
                    self.control_dt, self._posture_axis, self._penalised, task.gap_decay, task.contact_weight,
                    task.contact_height, task.min_base_height, task.max_tilt, int(task.end_on_penalised_contact),
                    self.max_episode_length, w["episode_step"]],
            outputs=[w["reward"], w["gap_term"], w["angle_term"], w["contact_term"], w["com_error"], w["com_target"],
                     w["foot_contact_out"], w["leg_contact_out"],
                     w["terminated"], w["truncated"], w["done"], w["episode_length"], w["diverged_count"]],
        )

    def _observe(self, mask, only_masked: bool, measure: bool = True):
        w, L = self.wp, self.layout
        if measure:
            self._measure(mask, only_masked)
        wp.launch(
            compute_observations,
            dim=self.num_envs,
            inputs=[self.state_0.joint_q, self.state_0.joint_qd, self._leg_coord, self._leg_dof, L.coords_per_world,
                    L.dofs_per_world, self._default_q_wp, self.state_0.body_q, self.state_0.body_qd, L.bodies_per_world,
                    L.base_body, w["com"], w["foot_contact"], w["diverged"], w["target_origin"], w["target_heading"],
                    self.task.target_speed, self.control_dt, self._posture_axis, self._penalised, w["episode_step"],
                    self.max_episode_length, w["last_action"], w["choice"], mask, int(only_masked), OBS_DIM, STATE_DIM],
            outputs=[self._obs_flat, self._state_flat],
        )

    def _reset_masked(self, mask, solver_mask):
        w, L = self.wp, self.layout
        wp.launch(
            reset_worlds,
            dim=self.num_envs,
            inputs=[mask, self._reset_params, self._leg_coord, self._leg_dof, L.root_coord, L.root_dof, L.coords_per_world,
                    L.dofs_per_world, self._default_q_wp],
            outputs=[self.state_0.joint_q, self.state_0.joint_qd, w["episode_count"], w["episode_step"], w["target_origin"],
                     w["target_heading"], w["stiffness_scale"], w["damping_scale"], w["joint_static_error"],
                     w["joint_target"], w["last_action"], w["choice"]],
        )
        newton.eval_fk(self.model, self.state_0.joint_q, self.state_0.joint_qd, self.state_0, mask=mask)
        self.solver.reset(self.state_0, world_mask=solver_mask, flags=0)
