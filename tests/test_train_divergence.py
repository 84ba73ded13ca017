"""A diverging world during training is reset, counted in the metrics, and never reaches the learner."""

import numpy as np
import torch

from warp_quad.learn.config import for_device, update_from_dict
from warp_quad.learn.env_factory import make_env
from warp_quad.learn.runner import Runner


def test_diverged_world_is_counted_and_training_goes_on(tmp_path):
    cfg = update_from_dict(
        for_device("cpu"), {"num_envs": 3, "run_dir": str(tmp_path), "progress": False, "max_samples": 3 * 24 * 2}
    )
    cfg.learner.num_steps_per_env = 4
    env = make_env(cfg)
    runner = Runner(env, cfg)
    runner.iterate()
    qd = env.state_0.joint_qd.numpy().reshape(3, -1)
    qd[1, :] = np.inf
    env.state_0.joint_qd.assign(qd.ravel())
    row = runner.iterate()
    assert row["diverged_resets"] == 1
    for p in runner.alg.policy.parameters():
        assert torch.isfinite(p).all()
    assert runner.iterate()["diverged_resets"] == 0
