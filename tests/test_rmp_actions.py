"""The `ours` action format: (choice, offsets) runs the leg RMPs on the device inside env.step."""

import numpy as np
import pytest
import torch

from warp_quad.env.config import ActionConfig, EnvConfig
from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.rmp import leg_rmp

N = 3


@pytest.fixture(scope="module")
def env():
    return QuadrupedEnv(EnvConfig(num_envs=N, action=ActionConfig(mode="ours")), randomize=False)


def test_rmp_correction_reaches_joint_targets(env):
    env.reset()
    offsets = torch.zeros(N, 4, 3)
    choice = torch.tensor([[0, 0, 0, 0], [1, 1, 1, 1], [0, 1, 0, 1]])
    for _ in range(5):
        env.step((choice, offsets))
    layer = env.action_layer
    # what the layer fed the RMP kernel, evaluated again through the public torch API
    q = torch.from_numpy(layer.leg_q.numpy())
    qd = torch.from_numpy(layer.leg_qd.numpy())
    com = torch.from_numpy(layer.com_trunk.numpy())
    target = torch.from_numpy(layer.com_target_trunk.numpy())
    env.step((choice, offsets))
    dq_env = torch.from_numpy(env.wp["rmp_dq"].numpy())
    dq_ref, _ = leg_rmp(q, qd, com, target, choice, env.geometry, dt=env.control_dt,
                        correction_clip=env.cfg.action.rmp_clip, correction_scale=env.cfg.action.rmp_scale,
                        reg=env.cfg.action.resolve_lambda)
    np.testing.assert_allclose(dq_env.numpy(), dq_ref.numpy(), atol=1e-6)
    assert dq_env.abs().max() > 1e-4  # the RMPs do act
    assert not torch.allclose(dq_env[0], dq_env[1])  # and the choice matters
    target_q = env.torch["joint_target"]
    expected = torch.from_numpy(env.default_q) + dq_env
    torch.testing.assert_close(target_q, expected, atol=1e-6, rtol=0)
    # the last choice is observed by each agent
    assert torch.equal(env.obs[:, :, 28].long(), choice)


def test_ours_env_accepts_plain_offsets_and_rejects_float_choices(env):
    env.reset()
    obs, state, reward, terminated, truncated, info = env.step(torch.zeros(N, 4, 3))
    assert torch.isfinite(obs).all()
    with pytest.raises(ValueError, match="integer tensor"):
        env.step((torch.zeros(N, 4), torch.zeros(N, 4, 3)))
