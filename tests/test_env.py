"""QuadrupedEnv on the CPU with a few worlds: standing, rewards, penalties, resets, zero-copy views, divergence."""

import math

import numpy as np
import pytest
import torch
import warp as wp

from warp_quad.env.quadruped import QuadrupedEnv
from warp_quad.kernels.env.observations import OBS_DIM, STATE_DIM

N = 4


@pytest.fixture(scope="module")
def env():
    return QuadrupedEnv(task="walk4", num_envs=N, device="cpu", seed=0, randomize=False)


def standing_pose(env, world_xy=(0.0, 0.0), height=None):
    """Joint coordinates of all worlds: trunk level at `height`, legs in the standing pose."""
    L = env.layout
    q = env.model.joint_q.numpy().reshape(N, L.coords_per_world).copy()
    q[:, L.root_coord : L.root_coord + 7] = [world_xy[0], world_xy[1], height or env.standing_height, 0, 0, 0, 1]
    q[:, L.joint_coord.ravel()] = env.default_q.ravel()
    return q


def test_shapes_and_dims(env):
    obs, state = env.reset()
    assert env.num_agents == 4 and env.obs_dim == OBS_DIM and env.state_dim == STATE_DIM
    assert obs.shape == (N, 4, OBS_DIM) and state.shape == (N, STATE_DIM)
    assert obs.device == env.device == torch.device("cpu")
    obs, state, reward, terminated, truncated, info = env.step(torch.zeros(N, 4, 3))
    assert reward.shape == (N, 4) and terminated.dtype == torch.bool and truncated.shape == (N,)
    assert set(info["reward_terms"]) == {"gap", "angle", "contact_penalty", "fall"}
    assert info["com_error"].shape == (N, 3) and info["foot_contact"].shape == (N, 4)


def test_returned_tensors_are_views_of_warp_buffers(env):
    obs, state = env.reset()
    ptr = obs.data_ptr()
    assert ptr == env.buffers.obs.ptr and state.data_ptr() == env.buffers.state.ptr
    obs2, state2, reward, *_ = env.step(torch.zeros(N, 12))
    assert obs2.data_ptr() == ptr and reward.data_ptr() == env.buffers.out.reward.ptr
    env.buffers.out.reward.fill_(3.25)  # a write on the Warp side shows in torch without a copy
    assert torch.all(reward == 3.25)


def test_zero_actions_keep_robots_standing(env):
    env.reset()
    zero = torch.zeros(N, 4, 3)
    heights = []
    for _ in range(int(3.0 / env.control_dt)):  # 3 s
        obs, state, reward, terminated, truncated, info = env.step(zero)
        assert not terminated.any()
        heights.append(state[:, 15].clone())
    final = heights[-1]
    # PD sag with the paper's gains: the trunk settles ~3 cm below the nominal 0.549 m (docs/ENVIRONMENT.md, "Tasks")
    assert torch.all((final > 0.48) & (final < 0.56)), final
    assert torch.all((heights[-1] - heights[-50]).abs() < 5e-3)  # settled, not sinking
    assert torch.all(info["foot_contact"] == 1.0)


def test_reward_terms_on_hand_set_states():
    env = QuadrupedEnv(task="walk4", num_envs=N, device="cpu", seed=0, randomize=False)
    env.reset()
    q = standing_pose(env)
    # world 1: trunk 0.1 m ahead of its target in x; world 2: trunk pitched by 0.3 rad; world 3: both
    origin = env.views.target_origin.numpy().copy()
    com_offset = env.com_offset
    base_for_target = origin - np.array([com_offset[0], com_offset[1], 0.0])
    q[:, 0:2] = base_for_target[:, 0:2]
    q[:, 2] = origin[:, 2] - com_offset[2]
    q[1, 0] += 0.1
    pitch = 0.3
    q[2, 3:7] = [0.0, math.sin(pitch / 2), 0.0, math.cos(pitch / 2)]
    env.set_joint_state(q, np.zeros((N, env.layout.dofs_per_world)))
    env.views.episode_step.fill_(-1)  # score as step t = 0: target at its origin, decay weight 1
    env.views.target_heading.zero_()
    reward, terminated, truncated, info = env.score_current_state()
    err = info["com_error"].numpy()
    np.testing.assert_allclose(err[0], 0.0, atol=1e-5)
    np.testing.assert_allclose(err[1], [0.1, 0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(info["com_target"].numpy(), origin, atol=1e-6)  # t = 0: the target is at its origin
    gap = info["reward_terms"]["gap"].numpy()
    angle = info["reward_terms"]["angle"].numpy()
    expected_gap = 4.0 * np.exp(-np.abs(err).sum(1))
    np.testing.assert_allclose(gap, expected_gap, rtol=1e-5)
    assert gap[0] == pytest.approx(4.0, abs=1e-4) and gap[1] == pytest.approx(4.0 * math.exp(-0.1), rel=1e-4)
    assert angle[0] == pytest.approx(1.0, abs=1e-4) and angle[2] == pytest.approx(math.exp(-pitch), rel=1e-4)
    assert torch.all(info["reward_terms"]["contact_penalty"] == 0.0)  # walk4 penalises no leg
    team = reward.sum(1).numpy()
    np.testing.assert_allclose(team, gap + angle, rtol=1e-5)


def test_gap_decays_with_episode_time():
    env = QuadrupedEnv(task="walk4", num_envs=N, device="cpu", seed=0, randomize=False)
    env.reset()
    env.views.episode_step.fill_(99)  # scored as t = 100
    reward, _, _, info = env.score_current_state()
    err = info["com_error"].numpy()
    expected = 4.0 * env.task.gap_decay**100 * np.exp(-np.abs(err).sum(1))
    np.testing.assert_allclose(info["reward_terms"]["gap"].numpy(), expected, rtol=1e-4)


def test_penalised_foot_on_ground_triggers_penalty():
    env = QuadrupedEnv(task="walk3", num_envs=N, device="cpu", seed=0, randomize=False)
    assert env.task.penalised_legs == ("LF",)
    env.reset()
    zero = torch.zeros(N, 4, 3)
    for _ in range(10):
        obs, state, reward, terminated, truncated, info = env.step(zero)
    assert torch.all(info["foot_contact"][:, 0] == 1.0)
    assert torch.allclose(
        info["reward_terms"]["contact_penalty"], torch.full((N,), env.task.reward_weights["contact_penalty"])
    )
    # the penalised leg's agent gets exactly w_c less than the others
    assert torch.allclose(
        reward[:, 1] - reward[:, 0], torch.full((N,), -env.task.reward_weights["contact_penalty"]), atol=1e-6
    )
    # lift the LF foot high above the ground: the penalty goes away
    q = standing_pose(env, height=1.0)
    env.set_joint_state(q, np.zeros((N, env.layout.dofs_per_world)))
    reward, terminated, truncated, info = env.score_current_state()
    assert torch.all(info["reward_terms"]["contact_penalty"] == 0.0)


def test_fall_term_charges_the_step_that_ends_in_a_fall():
    from warp_quad.env.config import TaskConfig

    scored = []
    for weights in (None, {"fall": -200.0}):
        env = QuadrupedEnv(task=TaskConfig(name="walk4", reward_weights=weights), num_envs=N, device="cpu", seed=0)
        env.reset()
        q = standing_pose(env)
        q[1, 2] = 0.5 * env.task.min_base_height  # world 1's trunk below the fall height, the others standing
        env.set_joint_state(q, np.zeros((N, env.layout.dofs_per_world)))
        scored.append(env.score_current_state())
    (reward, terminated, truncated, info), (charged, charged_terminated, _, charged_info) = scored
    assert terminated.tolist() == [False, True, False, False] == charged_terminated.tolist()
    assert torch.all(info["reward_terms"]["fall"] == 0.0)  # weight 0 by default: the paper's reward
    assert charged_info["reward_terms"]["fall"].tolist() == [0.0, -200.0, 0.0, 0.0]
    torch.testing.assert_close(charged - reward, torch.tensor([0.0, -50.0, 0.0, 0.0]).unsqueeze(1).expand(N, 4))


def test_reward_weights_scale_their_terms_and_agent_rewards():
    from warp_quad.env.config import TaskConfig

    weights = {"gap": 0.5, "angle": 1.0, "contact_penalty": -3.0}
    results = []
    for task in (TaskConfig(name="walk3"), TaskConfig(name="walk3", reward_weights=weights)):
        env = QuadrupedEnv(task=task, num_envs=N, device="cpu", seed=0, randomize=False)
        env.reset()
        for _ in range(10):  # the same physics in both: the penalised LF foot stands on the ground
            reward, _, _, info = env.step(torch.zeros(N, 4, 3))[2:]
        results.append((reward.clone(), {k: v.clone() for k, v in info["reward_terms"].items()}))
    (reward0, terms0), (reward1, terms1) = results
    defaults = {"gap": 1.0, "angle": 0.25, "contact_penalty": -1.0}
    for name, weight in weights.items():
        torch.testing.assert_close(terms1[name], terms0[name] * (weight / defaults[name]), rtol=1e-6, atol=1e-6)
    assert torch.allclose(terms1["contact_penalty"], torch.full((N,), -3.0))
    per_agent = {name: terms1[name] / 4 for name in ("gap", "angle")}  # team-wide terms, the same for every leg
    for leg in range(4):
        expected = per_agent["gap"] + per_agent["angle"] - (3.0 if leg == 0 else 0.0)
        torch.testing.assert_close(reward1[:, leg], expected, atol=1e-5, rtol=0)


def test_masked_reset_resets_only_masked_worlds():
    env = QuadrupedEnv(task="walk4", num_envs=N, device="cpu", seed=3, randomize=True)
    env.reset()
    gen = torch.Generator().manual_seed(0)
    for _ in range(20):
        env.step(torch.randn(N, 4, 3, generator=gen))
    before = env.state_0.joint_q.numpy().reshape(N, -1).copy()
    steps_before = env.views.episode_step.clone()
    mask = np.array([False, True, False, True, False])
    masked = wp.array(mask, dtype=bool)
    env._reset_worlds(masked[:N], masked)
    after = env.state_0.joint_q.numpy().reshape(N, -1)
    L = env.layout
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    for w in (1, 3):
        np.testing.assert_allclose(after[w, L.joint_coord.ravel()], env.default_q.ravel(), atol=1e-6)
        assert after[w, L.root_coord + 2] == pytest.approx(env.standing_height + 0.02, abs=1e-5)
        assert not np.allclose(after[w], before[w])
    steps = env.views.episode_step
    assert steps[1] == 0 and steps[3] == 0 and torch.equal(steps[[0, 2]], steps_before[[0, 2]])


def test_randomized_reset_draws_pose_within_paper_ranges():
    env = QuadrupedEnv(task="walk4", num_envs=16, device="cpu", seed=1, randomize=True)
    env.reset()
    q = env.state_0.joint_q.numpy().reshape(16, -1)
    L = env.layout
    xy = q[:, L.root_coord : L.root_coord + 2]
    assert np.all(np.linalg.norm(xy, axis=1) <= 0.6 + 1e-6) and np.linalg.norm(xy, axis=1).std() > 0.05
    kp = env.views.stiffness_scale.numpy()
    assert np.all((kp >= 0.5) & (kp <= 1.5)) and kp.std() > 0.05
    again = QuadrupedEnv(task="walk4", num_envs=16, device="cpu", seed=1, randomize=True)
    again.reset()
    np.testing.assert_array_equal(again.state_0.joint_q.numpy(), env.state_0.joint_q.numpy())  # seeded


def test_diverged_world_is_reset_and_reported():
    env = QuadrupedEnv(task="walk4", num_envs=N, device="cpu", seed=0, randomize=False)
    env.reset()
    zero = torch.zeros(N, 4, 3)
    env.step(zero)
    qd = env.state_0.joint_qd.numpy().reshape(N, -1)
    qd[2, :] = np.nan
    env.state_0.joint_qd.assign(qd.ravel())
    obs, state, reward, terminated, truncated, info = env.step(zero)
    assert int(info["diverged_resets"].item()) == 1
    assert bool(terminated[2]) and not terminated[[0, 1, 3]].any()
    assert reward[2].eq(0).all()
    for tensor in (obs, state, reward, info["terminal_obs"], info["terminal_state"], info["com_error"]):
        assert torch.isfinite(tensor).all()
    for _ in range(10):  # the world keeps simulating after its reset
        obs, state, reward, terminated, *_ = env.step(zero)
        assert torch.isfinite(obs).all() and not terminated.any()
    assert int(env.views.episode_step[2]) == 10


def test_nan_actions_do_not_poison_the_simulation(env):
    env.reset()
    bad = torch.zeros(N, 4, 3)
    bad[0, 0, 0] = float("nan")
    obs, state, reward, terminated, *_ = env.step(bad)
    assert torch.isfinite(obs).all() and torch.isfinite(reward).all()


def test_bad_action_shapes_raise(env):
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(4, 4, 3\) or \(4, 12\)"):
        env.step(torch.zeros(N, 3))
    with pytest.raises(ValueError, match="action.mode='ours'"):
        env.step((torch.zeros(N, 4, dtype=torch.long), torch.zeros(N, 4, 3)))


def test_time_limit_truncates():
    from warp_quad.env.config import EnvConfig, TaskConfig

    env = QuadrupedEnv(EnvConfig(num_envs=2, task=TaskConfig(name="walk4", episode_seconds=0.2)), randomize=False)
    env.reset()
    assert env.max_episode_length == 10
    for _ in range(10):
        obs, state, reward, terminated, truncated, info = env.step(torch.zeros(2, 4, 3))
    assert truncated.all() and not terminated.any()
    assert torch.all(info["episode_length"] == 10)
    assert torch.all(env.views.episode_step == 0)  # auto-reset


def test_state_snapshot_resumes_bit_exactly():
    env = QuadrupedEnv(task="walk3", num_envs=N, device="cpu", seed=5, randomize=True)
    env.reset()
    gen = torch.Generator().manual_seed(1)
    actions = [torch.randn(N, 4, 3, generator=gen) for _ in range(12)]
    for a in actions[:6]:
        env.step(a)
    snapshot = env.get_state()
    for a in actions[6:]:
        obs, state, reward, *_ = env.step(a)
    expected = (obs.clone(), state.clone(), reward.clone())
    env.set_state(snapshot)
    for a in actions[6:]:
        obs, state, reward, *_ = env.step(a)
    for got, want in zip((obs, state, reward), expected):
        assert torch.equal(got, want)


def _standing_with_lf_folded(env):
    """Standing pose with the LF leg folded up (hip flexed, knee bent) so its foot clears the ground."""
    q = standing_pose(env)
    L = env.layout
    hfe, kfe = L.joint_coord[0, 1], L.joint_coord[0, 2]
    q[:, hfe] += 0.9 if env.default_q[0, 1] > 0 else -0.9
    q[:, kfe] += -1.2 if env.default_q[0, 2] < 0 else 1.2
    return q


def _env_at_rest(**task):
    """A reset env of the task (TaskConfig fields), no randomisation, and a zero joint velocity to pose it with."""
    from warp_quad.env.config import TaskConfig

    env = QuadrupedEnv(task=TaskConfig(**task), num_envs=N, device="cpu", seed=0, randomize=False)
    env.reset()
    return env, np.zeros((N, env.layout.dofs_per_world))


@pytest.mark.parametrize("end_on_contact", [False, True])
def test_penalised_contact_ends_the_episode_only_when_asked(end_on_contact):
    env, zero = _env_at_rest(name="walk3", end_on_penalised_contact=end_on_contact)
    env.set_joint_state(standing_pose(env), zero)  # all four feet down: LF is penalised
    _, terminated, truncated, info = env.score_current_state()
    assert torch.all(info["leg_contact"] == 1.0)
    assert torch.all(terminated == end_on_contact) and not truncated.any()
    env.set_joint_state(_standing_with_lf_folded(env), zero)  # only the allowed legs touch
    _, terminated, _, info = env.score_current_state()
    assert torch.all(info["leg_contact"][:, 0] == 0.0) and torch.all(info["leg_contact"][:, 1:] == 1.0)
    assert not terminated.any()


@pytest.mark.parametrize("end_on_thigh", [False, True])
def test_thigh_contact_is_a_knee_on_the_ground_and_ends_the_episode_only_when_asked(end_on_thigh):
    env, zero = _env_at_rest(name="walk4", end_on_thigh_contact=end_on_thigh)
    env.set_joint_state(standing_pose(env), zero)  # on four feet
    _, terminated, _, info = env.score_current_state()
    assert torch.all(info["leg_contact"] == 1.0) and torch.all(info["thigh_contact"] == 0.0)
    assert not terminated.any()
    env.set_joint_state(standing_pose(env, height=0.5 * env.standing_height), zero)  # sunk: the knees down too
    _, terminated, _, info = env.score_current_state()
    assert torch.all(info["thigh_contact"] == 1.0)
    assert torch.all(terminated == end_on_thigh)


def test_penalised_contact_ends_the_episode_only_after_its_grace_period():
    env, zero = _env_at_rest(name="walk3", end_on_penalised_contact=True, penalised_contact_grace_s=0.06)
    assert env.control_dt == pytest.approx(0.02)  # the grace is three control steps
    env.set_joint_state(standing_pose(env), zero)  # LF down from the start
    ended = [bool(env.score_current_state()[1].any()) for _ in range(5)]
    assert ended == [False, False, False, True, True]


@pytest.mark.parametrize("grace", [-0.5, 20.0, "2"])
def test_a_grace_period_outside_the_episode_is_refused(grace):
    from warp_quad.env.config import TaskConfig
    from warp_quad.utils.config import ConfigError

    with pytest.raises(ConfigError, match="penalised_contact_grace_s"):
        TaskConfig(name="walk1", end_on_penalised_contact=True, penalised_contact_grace_s=grace)
    with pytest.raises(ConfigError, match="end_on_thigh_contact must be true or false"):
        TaskConfig(name="walk1", end_on_thigh_contact="yes")


def test_graph_warm_up_step_leaves_the_worlds_where_they_were():
    """On CUDA the first step runs one warm-up control step before capturing the graph; it must not count as a step."""
    gen = torch.Generator().manual_seed(3)
    actions = [0.5 * torch.randn(N, 4, 3, generator=gen) for _ in range(4)]
    plain, warmed = (QuadrupedEnv(task="walk3", num_envs=N, device="cpu", seed=2, randomize=True) for _ in range(2))
    plain.reset()
    warmed.reset()
    warmed.load_actions(actions[0])
    warmed._warm_up()  # what _capture runs before wp.ScopedCapture
    for a in actions:
        want = [t.clone() for t in plain.step(a)[:3]]
        got = warmed.step(a)[:3]
        for g, w in zip(got, want):
            assert torch.equal(g, w)
