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
    dq_env = torch.from_numpy(env.action_layer.joint_correction.numpy())
    dq_ref, _ = leg_rmp(
        q,
        qd,
        com,
        target,
        choice,
        env.geometry,
        dt=env.control_dt,
        correction_clip=env.cfg.action.rmp_clip,
        correction_scale=env.cfg.action.rmp_scale,
        reg=env.cfg.action.resolve_lambda,
    )
    np.testing.assert_allclose(dq_env.numpy(), dq_ref.numpy(), atol=1e-6)
    assert dq_env.abs().max() > 1e-4  # the RMPs do act
    assert not torch.allclose(dq_env[0], dq_env[1])  # and the choice matters
    target_q = env.views.joint_target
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


def _rmp_reference(env, choice):
    """dq the leg RMPs give for `choice` at the inputs the action layer gathered this step."""
    layer = env.action_layer
    q, qd = torch.from_numpy(layer.leg_q.numpy()), torch.from_numpy(layer.leg_qd.numpy())
    com, target = torch.from_numpy(layer.com_trunk.numpy()), torch.from_numpy(layer.com_target_trunk.numpy())
    dq, _ = leg_rmp(
        q,
        qd,
        com,
        target,
        choice,
        env.geometry,
        dt=env.control_dt,
        correction_clip=env.cfg.action.rmp_clip,
        correction_scale=env.cfg.action.rmp_scale,
        reg=env.cfg.action.resolve_lambda,
    )
    return dq


@pytest.mark.parametrize("mode", ["learned", "target", "collision", "random"])
def test_choice_mode_decides_the_rmp_the_env_applies(mode):
    env = QuadrupedEnv(EnvConfig(num_envs=N, seed=5, action=ActionConfig(mode="ours", choice=mode)), randomize=False)
    env.reset()
    policy_choice = torch.tensor([[0, 1, 0, 1], [1, 1, 1, 1], [0, 0, 0, 0]])
    applied = []
    for _ in range(12):
        _, _, _, _, _, info = env.step((policy_choice, torch.zeros(N, 4, 3)))
        step_choice = info["rmp_choice"].clone().long()
        applied.append(step_choice)
        # the correction the joint targets got is the RMP of the applied choice
        np.testing.assert_allclose(
            env.action_layer.joint_correction.numpy(), _rmp_reference(env, step_choice).numpy(), atol=1e-6
        )
        assert torch.equal(env.obs[:, :, 28].long(), step_choice)  # the agents observe the applied choice
    applied = torch.stack(applied)  # [T, N, 4]
    if mode == "learned":
        assert torch.equal(applied, policy_choice.expand_as(applied))
    elif mode in ("target", "collision"):
        assert torch.all(applied == ("target", "collision").index(mode))
    else:
        assert 0.3 < applied.float().mean() < 0.7  # a fair coin over 144 leg-steps
        assert not torch.equal(applied[0], applied[1])  # drawn anew every step


def test_random_choice_is_keyed_by_seed_and_global_world():
    def draws(num_envs, offset, seed):
        env = QuadrupedEnv(
            EnvConfig(num_envs=num_envs, seed=seed, action=ActionConfig(mode="ours", choice="random")), randomize=False
        )
        env.set_world_offset(offset)
        env.reset()
        return torch.stack([env.step(torch.zeros(num_envs, 4, 3))[5]["rmp_choice"].clone() for _ in range(6)])

    both = draws(2, 0, seed=1)
    assert torch.equal(draws(1, 1, seed=1)[:, 0], both[:, 1])  # world 1 draws the same alone as in a batch
    assert not torch.equal(draws(2, 0, seed=2), both)


def test_choice_override_needs_select_composition():
    from warp_quad.env.config import ConfigError

    with pytest.raises(ConfigError, match="rmp_composition='select'"):
        ActionConfig(mode="ours", choice="target", rmp_composition="blend")
