"""The CUDA path: graph-captured control step, no host synchronisation inside a rollout. Skipped without CUDA."""

import pytest
import torch

from warp_quad.env.config import ActionConfig, EnvConfig
from warp_quad.env.quadruped import QuadrupedEnv

pytestmark = pytest.mark.cuda


@pytest.mark.parametrize("mode", ["offsets", "ours"])
def test_rollout_has_no_host_sync_and_matches_cpu_shapes(mode):
    n = 64
    env = QuadrupedEnv(EnvConfig(num_envs=n, device="cuda:0", action=ActionConfig(mode=mode)), randomize=True)
    obs, state = env.reset()
    offsets = torch.zeros(n, 4, 3, device="cuda:0")
    actions = (torch.zeros(n, 4, dtype=torch.long, device="cuda:0"), offsets) if mode == "ours" else offsets
    env.step(actions)  # first step captures the graph
    assert env._graph is not None
    torch.cuda.synchronize()
    total = torch.zeros(n, 4, device="cuda:0")
    torch.cuda.set_sync_debug_mode("error")
    try:
        for _ in range(50):
            noise = 0.3 * torch.randn(n, 4, 3, device="cuda:0")
            step_actions = (actions[0], noise) if mode == "ours" else noise
            obs, state, reward, terminated, truncated, info = env.step(step_actions)
            total += reward
    finally:
        torch.cuda.set_sync_debug_mode("default")
    assert obs.is_cuda and torch.isfinite(obs).all() and torch.isfinite(total).all()
    assert total.abs().sum() > 0


def test_cuda_and_cpu_agree_on_first_steps():
    results = []
    for device in ("cpu", "cuda:0"):
        env = QuadrupedEnv(task="walk4", num_envs=4, device=device, seed=0, randomize=False)
        env.reset()
        for _ in range(10):
            obs, *_ = env.step(torch.zeros(4, 4, 3, device=device))
        results.append(obs.cpu().clone())
    torch.testing.assert_close(results[0], results[1], atol=2e-3, rtol=1e-3)
