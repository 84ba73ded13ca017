"""Rollout storage: GAE with terminations and truncations, copies in, mini-batches."""

import pytest
import torch

from warp_quad.learn.storage import RolloutStorage

GAMMA, LAM = 0.9, 0.8


def _storage(T=3, N=3, A=1, choices=0):
    return RolloutStorage(T, N, A, actor_input_dim=2, state_dim=2, num_choices=choices, action_dim=1, device="cpu")


def _fill(storage, values, rewards, terminated, truncated, bootstrap):
    N, A = storage.num_envs, storage.num_agents
    for t in range(storage.num_steps):
        storage.add_policy_step(
            torch.zeros(N, A, 2),
            torch.zeros(N, 2),
            None,
            torch.zeros(N, A, 1),
            torch.zeros(N, A),
            values[t],
            None,
            torch.zeros(N, A, 1),
            torch.ones(N, A, 1),
        )
        storage.add_env_step(rewards[t], terminated[t], truncated[t], bootstrap[t])


def test_gae_against_hand_computed_case_with_termination_and_truncation():
    # world 0: no episode end; world 1: terminated at t=1; world 2: truncated at t=1 with V(terminal_state) = 10
    storage = _storage()
    values = torch.tensor([[0.5, 1.0, 1.0], [0.5, 2.0, 2.0], [0.5, 3.0, 3.0]]).unsqueeze(-1)  # [T, N, 1]
    rewards = torch.tensor([[1.0, 1.0, 1.0], [1.0, 2.0, 2.0], [1.0, 3.0, 3.0]]).unsqueeze(-1)
    terminated = torch.tensor([[False] * 3, [False, True, False], [False] * 3])
    truncated = torch.tensor([[False] * 3, [False, False, True], [False] * 3])
    bootstrap = torch.zeros(3, 3, 1)
    bootstrap[1, 2, 0] = 10.0
    _fill(storage, values, rewards, terminated, truncated, bootstrap)
    storage.compute_returns(torch.tensor([[0.5], [4.0], [4.0]]), GAMMA, LAM)

    gl = GAMMA * LAM  # 0.72
    # world 0: every delta = 1 + 0.9 * 0.5 - 0.5 = 0.95
    w0 = [0.95 + gl * (0.95 + gl * 0.95), 0.95 + gl * 0.95, 0.95]
    # world 1: t2: 3 + 0.9*4 - 3 = 3.6; t1 (terminated): 2 + 0 - 2 = 0, chain cut; t0: 1 + 0.9*2 - 1 = 1.8 (+ 0.72 * 0)
    w1 = [1.8, 0.0, 3.6]
    # world 2: t1 (truncated): 2 + 0.9*10 - 2 = 9, chain cut; t0: 1.8 + 0.72 * 9
    w2 = [1.8 + gl * 9.0, 9.0, 3.6]
    expected = torch.tensor([w0, w1, w2]).T.unsqueeze(-1)  # [T, N, 1]
    torch.testing.assert_close(storage.advantages, expected)
    torch.testing.assert_close(storage.returns, expected + values)


def test_gae_runs_per_agent():
    storage = _storage(T=2, N=1, A=2)
    values = torch.tensor([[[1.0, 0.0]], [[1.0, 0.0]]])
    rewards = torch.tensor([[[0.0, 1.0]], [[0.0, 1.0]]])
    no = torch.zeros(2, 1, dtype=torch.bool)
    _fill(storage, values, rewards, no, no, torch.zeros(2, 1, 2))
    storage.compute_returns(torch.tensor([[1.0, 0.0]]), GAMMA, LAM)
    # agent 0: deltas 0 + 0.9 - 1 = -0.1; agent 1: deltas 1
    torch.testing.assert_close(storage.advantages[:, 0, 0], torch.tensor([-0.1 - GAMMA * LAM * 0.1, -0.1]))
    torch.testing.assert_close(storage.advantages[:, 0, 1], torch.tensor([1.0 + GAMMA * LAM, 1.0]))


def test_storage_copies_values_instead_of_keeping_references():
    storage = _storage(T=2, N=2, A=1)
    env_reward = torch.ones(2, 1)  # stands for an env buffer that is overwritten in place every step
    env_terminated = torch.zeros(2, dtype=torch.bool)
    for t in range(2):
        env_reward.fill_(float(t + 1))
        env_terminated.fill_(t == 0)
        storage.add_policy_step(
            torch.zeros(2, 1, 2),
            torch.zeros(2, 2),
            None,
            torch.zeros(2, 1, 1),
            torch.zeros(2, 1),
            torch.zeros(2, 1),
            None,
            torch.zeros(2, 1, 1),
            torch.ones(2, 1, 1),
        )
        storage.add_env_step(env_reward, env_terminated, env_terminated, torch.zeros(2, 1))
    env_reward.fill_(99.0)
    assert storage.rewards[:, :, 0].tolist() == [[1.0, 1.0], [2.0, 2.0]]
    assert storage.terminated.tolist() == [[True, True], [False, False]]


def test_full_storage_and_partial_rollout_raise():
    storage = _storage(T=1, N=1, A=1)
    with pytest.raises(RuntimeError, match="full rollout"):
        storage.compute_returns(torch.zeros(1, 1), GAMMA, LAM)
    _fill(
        storage,
        torch.zeros(1, 1, 1),
        torch.zeros(1, 1, 1),
        torch.zeros(1, 1, dtype=torch.bool),
        torch.zeros(1, 1, dtype=torch.bool),
        torch.zeros(1, 1, 1),
    )
    with pytest.raises(RuntimeError, match="full"):
        storage.add_policy_step(
            torch.zeros(1, 1, 2),
            torch.zeros(1, 2),
            None,
            torch.zeros(1, 1, 1),
            torch.zeros(1, 1),
            torch.zeros(1, 1),
            None,
            torch.zeros(1, 1, 1),
            torch.ones(1, 1, 1),
        )


def test_mini_batches_cover_every_env_step_once_per_epoch():
    T, N = 4, 6
    storage = RolloutStorage(T, N, 2, 1, 1, num_choices=3, action_dim=1, device="cpu")
    for t in range(T):
        index = (t * N + torch.arange(N)).float()  # unique id per env-step
        storage.add_policy_step(
            index.view(N, 1, 1).expand(N, 2, 1),
            index.view(N, 1),
            torch.zeros(N, 2, dtype=torch.long),
            torch.zeros(N, 2, 1),
            torch.zeros(N, 2),
            torch.zeros(N, 2),
            torch.zeros(N, 2, 3),
            torch.zeros(N, 2, 1),
            torch.ones(N, 2, 1),
        )
        storage.add_env_step(
            torch.zeros(N, 2), torch.zeros(N, dtype=torch.bool), torch.zeros(N, dtype=torch.bool), torch.zeros(N, 2)
        )
    torch.manual_seed(0)
    batches = list(storage.mini_batches(num_mini_batches=3, num_epochs=2))
    assert len(batches) == 6
    for epoch in range(2):
        ids = torch.cat([b["critic_inputs"][:, 0] for b in batches[3 * epoch : 3 * epoch + 3]])
        assert sorted(ids.long().tolist()) == list(range(T * N))
    b = batches[0]
    assert (
        b["actor_inputs"].shape == (8, 2, 1) and b["choices"].shape == (8, 2) and b["choice_logits"].shape == (8, 2, 3)
    )
    assert torch.equal(b["actor_inputs"][:, 0, 0], b["critic_inputs"][:, 0])  # agents of one env-step stay together


def test_a_policy_step_written_through_a_device_slot_lands_in_the_storage_row_it_names():
    # what the graphed policy step writes through (learn/graphed_act.py): the same rows as the Python index
    by_index, by_slot = _storage(T=3, N=2, A=2, choices=3), _storage(T=3, N=2, A=2, choices=3)
    g = torch.Generator().manual_seed(0)
    for t in range(3):
        step = [torch.randn(2, 2, 2, generator=g), torch.randn(2, 2, generator=g), torch.randint(3, (2, 2))]
        step += [torch.randn(2, 2, 1, generator=g), torch.randn(2, 2, generator=g), torch.randn(2, 2, generator=g)]
        step += [
            torch.randn(2, 2, 3, generator=g),
            torch.randn(2, 2, 1, generator=g),
            torch.ones(1, 1, 1).expand(2, 2, 1),
        ]
        by_index.add_policy_step(*step)
        by_slot.add_policy_step(*step, slot=torch.tensor([t]))
        for storage in (by_index, by_slot):
            storage.add_env_step(
                torch.zeros(2, 2), torch.zeros(2, dtype=torch.bool), torch.zeros(2, dtype=torch.bool), torch.zeros(2, 2)
            )
    for name in ("actor_inputs", "critic_inputs", "choices", "actions", "log_probs", "values", "choice_logits"):
        assert torch.equal(getattr(by_slot, name), getattr(by_index, name)), name
    assert torch.equal(by_slot.action_mean, by_index.action_mean) and by_slot.action_std.eq(1.0).all()
    assert by_slot.values.abs().sum() > 0  # rows were written, not left at zero
