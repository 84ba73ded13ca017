"""The sampling planner: K candidate knot sequences per evaluated robot, each rolled out in its own planning world.

One replan, for all E evaluated robots at once (P = E x K planning worlds in one QuadrupedEnv):

1. candidates = nominal + noise (candidate 0 of every robot is the nominal itself), clipped;
2. every planning world is cloned from its robot's current state and runs its candidate for H control steps
   through the env's own control step, so its return is the paper's reward R summed until the episode would end
   (minus a reference gait's foot-height cost where mpc.gait_weight > 0: warp_quad/mpc/gait.py, a trunk-height
   cost where mpc.height_weight > 0: warp_quad/kernels/env/stance.py, a support-polygon cost where
   mpc.support_weight > 0: warp_quad/kernels/env/support.py, and a joint-offset cost where
   mpc.effort_weight > 0: `candidate_effort`);
3. the robot's new nominal is the MPPI, best-of or rank combination of its candidates (warp_quad/mpc/update.py);
repeated `iterations` times with the noise shrinking by `noise_decay`. Between replans the robot plays the
nominal's first R actions, then the nominal is shifted R steps on (warm start).

The planning worlds share the evaluated worlds' model parameters (cloned) but not the per-step actuator noise:
the planner's model is the robot as built, and its rollouts are deterministic, so candidates compare fairly. On
CUDA step 2 (clone + H control steps + return sums) is one captured graph; steps 1 and 3 are a few torch kernels;
nothing syncs the host.
"""

from __future__ import annotations

import dataclasses

import torch
import warp as wp

from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.kernels.env.cloning import accumulate_return, start_returns
from warp_quad.kernels.env.gait import subtract_gait_cost
from warp_quad.kernels.env.stance import subtract_height_cost
from warp_quad.kernels.env.support import subtract_support_cost
from warp_quad.mpc.cloning import WorldCloner
from warp_quad.mpc.config import PlannerConfig, check_planning_budget
from warp_quad.mpc.gait import SwingPrior, gait_reference
from warp_quad.mpc.spline import spline_basis, spline_shift
from warp_quad.mpc.update import candidate_weights, combine_candidates

ACTION_DIM = 12  # 4 legs x 3 joint offsets


def planning_env_config(env_cfg, worlds: int, contact_weight: float = 1.0, fall_cost: float = 0.0):
    """The evaluated env's config with `worlds` worlds, no per-step actuator noise (see the module docstring), its
    reward's penalised-contact weight times `contact_weight` and a fall charged `fall_cost` on top of the task's
    own fall weight (the planner's objective only)."""
    randomization = dataclasses.replace(env_cfg.randomization, joint_dynamic_error=0.0)
    weights = dict(env_cfg.task.reward_weights)
    weights["contact_penalty"] *= contact_weight
    weights["fall"] -= fall_cost
    task = dataclasses.replace(env_cfg.task, reward_weights=weights)
    return dataclasses.replace(env_cfg, num_envs=worlds, world_offset=0, randomization=randomization, task=task)


class SamplingPlanner:
    """Plans for every world of `env` (the evaluated env). See the module docstring."""

    def __init__(self, env: QuadrupedEnv, cfg: PlannerConfig, seed: int = 0):
        self.env, self.cfg = env, cfg
        robots, samples, horizon, knots = env.num_envs, cfg.samples, cfg.horizon, cfg.knots
        self.planning_worlds = check_planning_budget(cfg, robots, str(env.device))
        self.planning = QuadrupedEnv(
            planning_env_config(env.cfg, self.planning_worlds, cfg.contact_weight, cfg.fall_cost)
        )
        self.planning.reset()
        self.cloner = WorldCloner(env, self.planning, samples)
        self._step_phases = self.planning.control_step_phases()
        penalised = tuple(self.planning.task.penalised_mask.tolist())
        self._supporting = wp.vec4(*(0.0 if leg else 1.0 for leg in penalised))
        self._gait = gait_reference(cfg, penalised, self.planning.control_dt)  # None: R alone
        self._swing = SwingPrior.build(
            cfg, penalised, env.default_q, env.cfg.sim.action_scale, env.control_dt, env.standing_height, env.device
        )  # None: the offsets alone
        self._model_offset = None  # world offset of the evaluated env whose model the planning worlds hold
        self._graph = None
        device = env.device

        with wp.ScopedDevice(env.wp_device):
            self._actions = wp.zeros((horizon, self.planning_worlds, 4, 3), dtype=float)  # candidate actions per step
            self._alive = wp.zeros(self.planning_worlds, dtype=int)
            self._returns = wp.zeros(self.planning_worlds, dtype=float)
        self.actions_torch = wp.to_torch(self._actions).view(horizon, self.planning_worlds, ACTION_DIM)
        self.returns_torch = wp.to_torch(self._returns)
        self.basis = spline_basis(horizon, knots).to(device=device, dtype=torch.float32)  # [H, knots]
        self.shift_matrix = spline_shift(horizon, knots, cfg.replan_every).to(device=device, dtype=torch.float32)
        self.nominal = torch.zeros(robots, knots, ACTION_DIM, device=device)
        self.candidates = torch.zeros(robots, samples, knots, ACTION_DIM, device=device)
        self._noise = torch.zeros_like(self.candidates)
        self._generator = torch.Generator(device=device)
        self._generator.manual_seed(seed)
        self._episode_step = env.views.episode_step
        self.env_steps = 0  # planning env-steps (worlds x control steps) spent so far

    # ------------------------------------------------------------------------------------------------ planning

    def plan(self) -> None:
        """Replan every robot from its current state: `iterations` rounds of sample, roll out, update."""
        # a robot whose episode just (re)started plans from scratch
        self.nominal.mul_((self._episode_step != 0).to(self.nominal.dtype).view(-1, 1, 1))
        if self._swing is not None and self.cfg.swing_stride > 0:
            self._swing.desired_velocity(self.env.state)
        for iteration in range(self.cfg.iterations):
            self.sample_candidates(self.cfg.noise * self.cfg.noise_decay**iteration)
            objective = self.rollout_returns(self.candidates)
            if self.cfg.effort_weight > 0:
                objective = objective - self.cfg.effort_weight * self.candidate_effort(self.candidates)
            weights = candidate_weights(objective, self.cfg.update, self.cfg.temperature)
            self.nominal.copy_(combine_candidates(weights, self.candidates))

    def sample_candidates(self, noise_std: float) -> None:
        self._noise.normal_(generator=self._generator)
        self._noise[:, 0].zero_()
        torch.add(self.nominal.unsqueeze(1), self._noise, alpha=noise_std, out=self.candidates)
        self.candidates.clamp_(-self.cfg.action_limit, self.cfg.action_limit)

    def rollout_returns(self, candidates: torch.Tensor) -> torch.Tensor:
        """Returns [E, K] of candidate knot sequences [E, K, knots, 12], each from its robot's current state."""
        self.sync_model()
        flat = candidates.reshape(self.planning_worlds, self.cfg.knots, ACTION_DIM)
        self.actions_torch.copy_(torch.einsum("hk,pkd->hpd", self.basis, flat))
        if self._swing is not None:  # the same stepping pattern under every candidate of a robot
            prior = self._swing.offsets(self._episode_step, self.cfg.horizon)
            self.actions_torch.view(self.cfg.horizon, self.env.num_envs, self.cfg.samples, ACTION_DIM).add_(
                prior.unsqueeze(2)
            )
        self._launch_rollout()
        self.env_steps += self.planning_worlds * self.cfg.horizon
        return self.returns_torch.view(self.env.num_envs, self.cfg.samples)

    def candidate_effort(self, candidates: torch.Tensor) -> torch.Tensor:
        """[E, K]: the mean squared joint offset of each candidate [E, K, knots, 12] summed over the horizon (the
        planner's offsets only: a swing prior under them costs nothing)."""
        return torch.einsum("hk,eskd->hesd", self.basis, candidates).square().mean(dim=3).sum(dim=0)

    def sync_model(self) -> None:
        """Copy the evaluated worlds' model parameters when they changed (a new batch: `set_world_offset`)."""
        offset = self.env.cfg.world_offset
        if offset != self._model_offset:
            with wp.ScopedDevice(self.env.wp_device):
                self.cloner.clone_model()
            self._model_offset = offset
            self._graph = None  # the solver's model arrays may have moved

    # ------------------------------------------------------------------------------------------------ control

    def action(self, phase: int) -> torch.Tensor:
        """Joint offsets [E, 4, 3] of the nominal sequence `phase` control steps after the last replan."""
        offsets = torch.einsum("k,ekd->ed", self.basis[phase], self.nominal)
        if self._swing is not None:
            offsets = offsets + self._swing.offsets(self._episode_step, 1)[0]
        return offsets.view(-1, 4, 3)

    def shift(self) -> None:
        """Move the nominal sequence replan_every steps on (warm start of the next replan)."""
        self.nominal.copy_(torch.einsum("jk,ekd->ejd", self.shift_matrix, self.nominal))

    # ------------------------------------------------------------------------------------------------ device work

    def _rollout_launches(self) -> None:
        """Clone, then H control steps of every planning world with its candidate's actions, summing R."""
        planning = self.planning
        self.cloner.clone_state()
        wp.launch(start_returns, dim=self.planning_worlds, inputs=[self._alive, self._returns])
        for step in range(self.cfg.horizon):
            wp.copy(planning.buffers.actuation.actions, self._actions[step])
            for _phase, launch in self._step_phases:  # the env's whole control step, as `step` runs it
                launch()
            if self._gait is not None:
                wp.launch(
                    subtract_gait_cost,
                    dim=self.planning_worlds,
                    inputs=[
                        planning.robot_args,
                        self._gait,
                        planning.state_0.body_q,
                        planning.buffers.episode,
                        planning.buffers.out.done,
                        self._alive,
                        self._returns,
                    ],
                )
            if self.cfg.height_weight > 0:
                wp.launch(
                    subtract_height_cost,
                    dim=self.planning_worlds,
                    inputs=[
                        float(self.cfg.height_weight),
                        float(self.cfg.height_tolerance),
                        planning.buffers.out.com_error,
                        planning.buffers.out.done,
                        self._alive,
                        self._returns,
                    ],
                )
            if self.cfg.support_weight > 0:
                wp.launch(
                    subtract_support_cost,
                    dim=self.planning_worlds,
                    inputs=[
                        planning.robot_args,
                        self._supporting,
                        float(self.cfg.support_weight),
                        float(self.cfg.support_tolerance),
                        planning.state_0.body_q,
                        planning.buffers.measured,
                        planning.buffers.out.done,
                        self._alive,
                        self._returns,
                    ],
                )
            wp.launch(
                accumulate_return,
                dim=self.planning_worlds,
                inputs=[planning.buffers.out.reward, planning.buffers.out.done, self._alive, self._returns],
            )

    def _launch_rollout(self) -> None:
        # ordered against torch's stream with events: torch writes the candidates and reads the returns
        with self.planning.ordered_with_torch():
            if not self.env.wp_device.is_cuda:
                self._rollout_launches()
                return
            if self._graph is None:
                self._rollout_launches()  # warm up: kernels compiled, the solver's lazy buffers allocated
                with wp.ScopedCapture(device=self.env.wp_device) as capture:
                    self._rollout_launches()
                self._graph = capture.graph
            wp.capture_launch(self._graph)
