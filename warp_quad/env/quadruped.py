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
from collections.abc import Callable

import newton
import numpy as np
import torch
import warp as wp

from warp_quad.env.actions import ActionLayer, make_action_layer
from warp_quad.env.buffers import EnvBuffers, TorchViews
from warp_quad.env.cloning import SIM_STATE, check_pair, clone_model, clone_state
from warp_quad.env.config import EnvConfig, TaskConfig
from warp_quad.env.kernel_args import actuation_args, reset_args, robot_args, task_args
from warp_quad.env.model import build_model, capacity_overflow_bits, make_solver, solver_warm_start, standing_com_offset
from warp_quad.env.randomization import ModelRandomizer
from warp_quad.env.robot import RobotLayout, default_joint_q, standing_base_height
from warp_quad.kernels.conventions import LEGS, RMP_CHOICES
from warp_quad.kernels.env.actuation import (
    advance_counter,
    collect_capacity_overflow,
    joint_targets_from_offsets,
    pd_torques,
)
from warp_quad.kernels.env.measurements import measure_worlds
from warp_quad.kernels.env.observations import compute_observations, observation_layouts
from warp_quad.kernels.env.resets import reset_worlds
from warp_quad.kernels.env.rewards import REWARD_TERM_NAMES, rewards_and_terminations
from warp_quad.kernels.env.world_state import ADDED_SINCE_SNAPSHOTS
from warp_quad.utils.warp_log import quiet_warp_module_log


class QuadrupedEnv:
    """Batched ANYmal C environment over `num_envs` Newton worlds. See the module docstring."""

    num_agents = 4
    agent_names = LEGS
    choice_names = RMP_CHOICES  # RMP chosen by the discrete action of `ours`

    def __init__(
        self,
        config: EnvConfig | None = None,
        *,
        task: str | TaskConfig | None = None,
        num_envs: int | None = None,
        device: str | None = None,
        seed: int | None = None,
        randomize: bool | None = None,
        **config_fields,
    ):
        self.cfg = cfg = _resolve_config(config, task, num_envs, device, seed, randomize, config_fields)
        quiet_warp_module_log()
        self.task = cfg.task  # the TaskConfig: the kernels' TaskParams are filled from it (env/kernel_args.py)
        self.num_envs = cfg.num_envs
        self.device = torch.device(cfg.device)
        self.wp_device = wp.get_device(cfg.device)
        self.obs_layout, self.state_layout = observation_layouts(cfg.task.failure_observed)
        self.obs_dim = self.obs_layout.dim
        self.state_dim = self.state_layout.dim
        self.control_dt = cfg.sim.dt * cfg.sim.decimation
        self.max_episode_length = max(1, int(round(self.task.episode_seconds / self.control_dt)))

        with wp.ScopedDevice(self.wp_device):
            self.model = build_model(cfg, self.wp_device)
            self.layout = RobotLayout(self.model)
            self.geometry = self.layout.leg_geometry(self.model)
            self.default_q = default_joint_q()
            self.standing_height = standing_base_height(self.geometry, self.default_q)
            self.com_offset = standing_com_offset(self.model, self.layout, self.default_q)
            self._randomizer = ModelRandomizer(self.model, self.layout)
            self.model_randomization = self._randomizer.apply(cfg.randomization, cfg.seed, cfg.world_offset)
            self.solver = make_solver(self.model, cfg.sim)
            # per-world overflow bits of each substep, reset by the solver every step (read on the device)
            self._solver_observables = self.solver.observables({self.solver.ObservableKind.OVERFLOW})
            self._capacity_bits = capacity_overflow_bits()
            self.state_0 = self.model.state()
            self.state_1 = self.model.state()
            self.control = self.model.control()

            self.robot_args = robot_args(self.layout, self.model, self.default_q)
            self.task_args = task_args(self.task, cfg, self.control_dt, self.max_episode_length)
            self.actuation_args = actuation_args(cfg)
            self.reset_args = reset_args(cfg, self.task, self.standing_height, self.com_offset)
            self.buffers = EnvBuffers.allocate(self.num_envs, len(REWARD_TERM_NAMES), self.obs_dim, self.state_dim)
            self._obs_flat = self.buffers.obs.flatten()  # the observation kernel writes through flat views
            self._state_flat = self.buffers.state.flatten()
            self.action_layer: ActionLayer = make_action_layer(self)
        self._phases = self.control_step_phases()
        self._graph = None
        self._use_graph = self.wp_device.is_cuda and cfg.sim.cuda_graph

        self.views = v = TorchViews(self.buffers)
        self.obs, self.state, self.reward = v.obs, v.state, v.reward
        self.terminated, self.truncated = v.terminated, v.truncated
        self.info = {
            "reward_terms": {name: v.reward_terms[:, k] for k, name in enumerate(REWARD_TERM_NAMES)},
            "com_error": v.com_error,
            "com_target": v.com_target,
            "foot_contact": v.foot_contact_out,
            "leg_contact": v.leg_contact_out,
            "thigh_contact": v.thigh_contact_out,
            "failed_legs": v.failed_legs_out,
            "rmp_choice": v.applied_choice,
            "episode_length": v.episode_length,
            "terminal_obs": v.terminal_obs,
            "terminal_state": v.terminal_state,
            "diverged": v.diverged,
            "diverged_resets": v.diverged_resets,
            "nonfinite_actions": v.nonfinite_actions,
            "invalid_choices": v.invalid_choices,
            "contact_overflow": v.contact_overflow,
        }

    # ------------------------------------------------------------------------------------------------ API

    def reset(self):
        """Reset every world; returns (obs [N, 4, obs_dim], state [N, state_dim])."""
        b = self.buffers
        with self.ordered_with_torch():
            self._reset_worlds(b.all_worlds, b.all_worlds_mask)
            b.measured.diverged.zero_()
            self._measure(mask=b.all_worlds, only_masked=False)
            self._observe(mask=b.all_worlds, only_masked=False)
        return self.obs, self.state

    def step(self, actions):
        """Advance one control step.

        `actions`: [N, 4, 3] or [N, 12] joint offsets, or (choice [N, 4], offsets [N, 4, 3]).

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
        """Check `actions` (the formats of `step`) and copy them into the env's action buffers (a device copy).

        RMP choice ids outside [0, K) are refused on the CPU; on CUDA, where looking would be a host sync, they are
        counted per world in info["invalid_choices"] and clamped to the nearest valid id, on the device.
        """
        choice, offsets = self._parse_actions(actions)
        self.views.actions.copy_(offsets)
        if choice is None:
            self.views.invalid_choices.zero_()
            return
        num_choices = len(self.choice_names)
        invalid = (choice < 0) | (choice >= num_choices)  # before the copy into int32, which would wrap 2**32 to 0
        if not self.wp_device.is_cuda and bool(invalid.any()):
            bad = sorted(set(choice[invalid].tolist()))
            raise ValueError(
                f"RMP choice ids must be in [0, {num_choices}) ({', '.join(self.choice_names)}), got {bad}"
            )
        self.views.invalid_choices.copy_(invalid.sum(dim=1))
        self.views.choice.copy_(choice.clamp(0, num_choices - 1))

    # ------------------------------------------------------------------------------------------------ the control step

    def control_step_phases(self) -> list[tuple[str, Callable[[], None]]]:
        """The control step as (phase name, launch function) pairs in the order `step` runs them (captured on CUDA).

        Names: rmp, joint targets, pd, physics (once per substep each), measurements, rewards, observations, resets.
        `bench profile` times them one by one; run in order after `load_actions`, they are one `step` without the graph.
        """
        phases = [("rmp", self.action_layer.apply), ("joint targets", self._joint_targets)]  # rmp: no-op for offsets
        for _ in range(self.cfg.sim.decimation):
            phases += [("pd", self._pd_torques), ("physics", self._physics_substep)]
        phases += [
            ("physics", self._end_substeps),
            ("measurements", self._measure_all),
            ("rewards", self._rewards),
            ("observations", self._observe_all),
            ("resets", self._reset_done),
        ]
        return phases

    def _control_step(self):
        """Kernel launches only (it is what the CUDA graph captures)."""
        for _name, launch in self._phases:
            launch()

    def _score(self):
        """Measure every world, then its reward, termination and observation (no physics, no resets)."""
        self.buffers.contact_overflow.zero_()  # no physics ran, so no contacts overflowed
        self._measure_all()
        self._rewards()
        self._observe(mask=self.buffers.all_worlds, only_masked=False)

    def _physics_substep(self):
        self.solver.step(
            self.state_0, self.state_1, self.control, None, self.cfg.sim.dt, observables=self._solver_observables
        )
        self.state_0, self.state_1 = self.state_1, self.state_0
        wp.launch(
            collect_capacity_overflow,
            dim=self.num_envs,
            inputs=[self._solver_observables.overflow, self._capacity_bits],
            outputs=[self.buffers.contact_overflow],
        )

    def _end_substeps(self):
        if self.cfg.sim.decimation % 2:
            # keep state_0 the same buffer every step, so a captured graph replays on fixed memory
            self.state_1.assign(self.state_0)
            self.state_0, self.state_1 = self.state_1, self.state_0
        wp.launch(advance_counter, dim=1, inputs=[self.buffers.step_counter])

    def _measure_all(self):
        self.buffers.out.diverged_resets.zero_()
        self._measure(mask=self.buffers.all_worlds, only_masked=False)

    def _observe_all(self):
        b = self.buffers
        self._observe(mask=b.all_worlds, only_masked=False)
        wp.copy(b.terminal_obs, b.obs)  # the learner bootstraps time-outs from these
        wp.copy(b.terminal_state, b.state)

    def _reset_done(self):
        """Worlds that ended start a new episode and are observed again."""
        b = self.buffers
        self._reset_worlds(b.out.done, b.done_mask)
        self._measure(mask=b.out.done, only_masked=True)
        self._observe(mask=b.out.done, only_masked=True)

    def _joint_targets(self):
        b = self.buffers
        b.nonfinite_actions.zero_()  # this step's fault counts start here (the first launch of a step)
        b.contact_overflow.zero_()
        wp.launch(
            joint_targets_from_offsets,
            dim=(self.num_envs, 4, 3),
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

    def _pd_torques(self):
        b, s = self.buffers, self.state_0
        wp.launch(
            pd_torques,
            dim=(self.num_envs, 4, 3),
            inputs=[self.robot_args, self.actuation_args, s.joint_q, s.joint_qd, b.episode, b.actuation],
            outputs=[self.control.joint_f],
        )

    def _measure(self, mask, only_masked: bool):
        b, s = self.buffers, self.state_0
        wp.launch(
            measure_worlds,
            dim=self.num_envs,
            inputs=[
                self.robot_args,
                self.task_args,
                s.body_q,
                s.body_qd,
                mask,
                int(only_masked),
                b.contact_overflow,
                b.measured,
            ],
        )

    def _rewards(self):
        b = self.buffers
        wp.launch(
            rewards_and_terminations,
            dim=self.num_envs,
            inputs=[self.robot_args, self.task_args, self.state_0.body_q, b.measured, b.episode, b.out],
        )

    def _observe(self, mask, only_masked: bool):
        b, s = self.buffers, self.state_0
        wp.launch(
            compute_observations,
            dim=self.num_envs,
            inputs=[
                self.robot_args,
                self.task_args,
                s.joint_q,
                s.joint_qd,
                s.body_q,
                s.body_qd,
                b.measured,
                b.episode,
                b.actuation,
                mask,
                int(only_masked),
            ],
            outputs=[self._obs_flat, self._state_flat],
        )

    def _reset_worlds(self, mask, solver_mask):
        """New episodes for the masked worlds: pose, target, per-episode randomisation, then FK and solver reset."""
        b, s = self.buffers, self.state_0
        wp.launch(
            reset_worlds,
            dim=self.num_envs,
            inputs=[self.robot_args, self.reset_args, mask],
            outputs=[s.joint_q, s.joint_qd, b.episode, b.actuation],
        )
        newton.eval_fk(self.model, s.joint_q, s.joint_qd, s, mask=mask)
        self.solver.reset(s, world_mask=solver_mask, flags=0)

    # ------------------------------------------------------------------------------------------------ tools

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
            self._score()
        return self.reward, self.terminated, self.truncated, self.info

    def set_world_offset(self, offset: int) -> None:
        """Make these worlds stand for worlds offset..offset+N-1 of a larger batch (batched evaluation).

        Redraws the model parameters and restarts the per-world random streams, so the next `reset` gives every
        world the same randomisation it would get in one environment of all the worlds. Host work: not in a rollout.
        """
        if not isinstance(offset, int) or offset < 0:
            raise ValueError(f"world offset must be a non-negative integer, got {offset!r}")
        cfg = self.cfg = dataclasses.replace(self.cfg, world_offset=offset)
        self.model_randomization = self._randomizer.apply(cfg.randomization, cfg.seed, cfg.world_offset)
        self.solver.notify_model_changed(
            newton.ModelFlags.BODY_INERTIAL_PROPERTIES | newton.ModelFlags.SHAPE_PROPERTIES
        )
        self.actuation_args = actuation_args(cfg)
        self.reset_args = reset_args(cfg, self.task, self.standing_height, self.com_offset)
        self.buffers.episode.episode_count.zero_()
        self.buffers.step_counter.zero_()
        self._graph = None  # the launch arguments are baked into the captured graph

    def clone_worlds_from(self, source: QuadrupedEnv, copies: int = 1) -> None:
        """Make world p a copy of world p // copies of `source` (an env of the same config, N / copies worlds): its
        simulator state and every per-world state field, so both step alike. Kernel launches only (capturable)."""
        check_pair(source, self, copies)
        with wp.ScopedDevice(self.wp_device):
            clone_state(source, self, copies)

    def clone_model_from(self, source: QuadrupedEnv, copies: int = 1) -> None:
        """Copy `source`'s per-world model parameters (mass, inertia, centre of mass, friction) the same way and tell
        the solver. Host work: not in a rollout or a capture."""
        check_pair(source, self, copies)
        with wp.ScopedDevice(self.wp_device):
            clone_model(source, self, copies)
        self._graph = None  # the solver's model arrays may have moved

    @property
    def graph_captured(self) -> bool:
        """Whether `step` replays a captured CUDA graph (after the first step on CUDA with sim.cuda_graph)."""
        return self._graph is not None

    def get_state(self) -> dict:
        """A host snapshot of everything that decides the next steps (for bit-exact checkpoint resume)."""
        return {key: array.numpy().copy() for key, array in self._snapshot_targets().items()}

    def set_state(self, snapshot: dict) -> None:
        """Restore a `get_state` snapshot taken from an environment with the same config."""
        targets = self._snapshot_targets()
        older = {f"buffer/{name}" for name in ADDED_SINCE_SNAPSHOTS} - set(snapshot)  # a checkpoint from before them
        missing = sorted(set(targets) - set(snapshot) - older)
        if missing:
            raise ValueError(f"environment snapshot lacks {missing}")
        for key in older:
            targets.pop(key).zero_()
        for key, array in targets.items():
            value = np.asarray(snapshot[key])
            shape = array.numpy().shape  # vector dtypes add their length
            if value.shape != shape:
                raise ValueError(f"environment snapshot {key} has shape {value.shape}, this env needs {shape}")
            array.assign(value)

    def _snapshot_targets(self) -> dict[str, wp.array]:
        targets = {f"buffer/{name}": array for name, array in self.buffers.snapshot_arrays().items()}
        targets.update({f"sim/{name}": getattr(self.state_0, name) for name in SIM_STATE})
        targets["sim/joint_f"] = self.control.joint_f
        targets["solver/qacc_warmstart"] = solver_warm_start(self.solver)
        return targets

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
                raise ValueError(
                    "this environment was built with action.mode='offsets'; build it with action.mode='ours' "
                    "to pass (choice, offsets) actions"
                )
            choice = torch.as_tensor(choice, device=self.device)
            if choice.shape != (n, 4) or choice.dtype.is_floating_point:
                raise ValueError(
                    f"RMP choice must be an integer tensor of shape ({n}, 4), got {tuple(choice.shape)} {choice.dtype}"
                )
        actions = torch.as_tensor(actions, device=self.device)
        if not actions.dtype.is_floating_point:
            raise ValueError(f"joint-offset actions must be floating point, got {actions.dtype}")
        if actions.shape == (n, 12):
            actions = actions.view(n, 4, 3)
        if actions.shape != (n, 4, 3):
            raise ValueError(
                f"joint-offset actions must have shape ({n}, 4, 3) or ({n}, 12), got {tuple(actions.shape)}"
            )
        return choice, actions

    def _capture(self):
        self._warm_up()
        with wp.ScopedCapture(device=self.wp_device) as capture:
            self._control_step()
        self._graph = capture.graph

    def _warm_up(self):
        """One control step outside any capture (compiles every kernel, lets the solver allocate its lazy buffers),
        then the state put back: the step that captures the graph must advance the worlds once, like any other."""
        snapshot = self.get_state()  # host copies, once per capture
        self._control_step()
        self.set_state(snapshot)

    # the simulator's current state as torch views (no copy), for playback, USD export and the soak benchmark

    def simulator_state(self) -> dict[str, torch.Tensor]:
        """Flat views of the current joint_q, joint_qd, body_q and body_qd (all worlds, Newton's layout)."""
        return {name: wp.to_torch(getattr(self.state_0, name)) for name in ("joint_q", "joint_qd", "body_q", "body_qd")}

    def body_poses(self) -> torch.Tensor:
        """[num_envs, bodies, 7] current body poses in the world frame (position, quaternion xyzw)."""
        return wp.to_torch(self.state_0.body_q).view(self.num_envs, self.layout.bodies_per_world, 7)

    def joint_positions(self) -> torch.Tensor:
        """[num_envs, coords] current generalised coordinates (floating base, then the joints)."""
        return wp.to_torch(self.state_0.joint_q).view(self.num_envs, self.layout.coords_per_world)


def _resolve_config(config, task, num_envs, device, seed, randomize, config_fields) -> EnvConfig:
    """An EnvConfig from either a config or its fields as keywords, with the shortcut keywords applied."""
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
