"""The MPC as a policy: act(obs, state) -> joint offsets, replanning every R control steps.

    controller = MPCController(env, for_device("cpu"), seed=0)   # warp_quad.mpc.config.for_device
    obs, state = env.reset()
    for _ in range(steps):
        actions, _ = controller(obs, state)
        obs, state, *_ = env.step(actions)

The observations are not used: the planner reads the simulator state of `env` itself (that is what an MPC with a
perfect model does). `cost()` states what it spent per control step.
"""

from __future__ import annotations

import torch

from warp_quad.env.config import ActionConfig, EnvConfig, TaskConfig
from warp_quad.mpc.config import PlannerConfig
from warp_quad.mpc.planner import SamplingPlanner


def mpc_env_config(task: str, seed: int, cfg: PlannerConfig) -> EnvConfig:
    """The environment the MPC is evaluated in (device cpu: the evaluation sets worlds and device): joint offsets,
    or with cfg.rmp the RMP layer with every leg on the target RMP (the planner adds its joint offsets on top)."""
    action = ActionConfig(mode="ours", choice="target") if cfg.rmp else ActionConfig(mode="offsets")
    return EnvConfig(seed=seed, task=TaskConfig(name=task), action=action)


class MPCController:
    def __init__(self, env, cfg: PlannerConfig, seed: int = 0):
        self.cfg = cfg
        self.planner = SamplingPlanner(env, cfg, seed=seed)
        self._phase = 0  # control steps since the last replan
        self._planned = False
        self.control_steps = 0

    def __call__(self, obs: torch.Tensor, state: torch.Tensor):
        if self._phase == 0:
            if self._planned:
                self.planner.shift()
            self.planner.plan()
            self._planned = True
        actions = self.planner.action(self._phase)
        self._phase = (self._phase + 1) % self.cfg.replan_every
        self.control_steps += 1
        return actions, None

    def cost(self) -> dict:
        """Planning worlds and planning env-steps per evaluated robot and control step (measured counts)."""
        robots = self.planner.env.num_envs
        per_step = self.planner.env_steps / max(1, self.control_steps * robots)
        return {
            "planning_worlds": self.planner.planning_worlds,
            "planning_worlds_per_robot": self.cfg.samples,
            "env_steps_per_control_step": per_step,
            "control_steps": self.control_steps,
        }
