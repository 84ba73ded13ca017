import numpy as np
import pytest
import torch

from warp_quad.eval.metrics import (
    alive_mask,
    com_abs_deviation,
    difference_interval,
    first_episode_outcome,
    rmp_choice_fractions,
    summarize_episodes,
    wilson_interval,
)


def _flags(horizon, num_worlds):
    return np.zeros((horizon, num_worlds), bool), np.zeros((horizon, num_worlds), bool)


def test_constant_offset_gives_that_offset_as_mean_absolute_deviation():
    horizon, num_worlds = 10, 3
    offset = np.array([0.02, -0.03, 0.05])
    com_error = np.broadcast_to(offset, (horizon, num_worlds, 3)).copy()
    terminated, truncated = _flags(horizon, num_worlds)
    truncated[-1] = True
    summary = summarize_episodes(com_error, terminated, truncated)
    np.testing.assert_allclose(summary.com_abs_dev_mean, np.abs(offset), rtol=1e-12)
    np.testing.assert_allclose(summary.com_abs_dev_std, 0.0, atol=1e-15)
    assert summary.successes == 3 and summary.falls == 0 and summary.success_rate == 1.0
    assert summary.mean_episode_length == horizon


def test_fall_at_known_step_ends_the_episode_and_later_steps_are_ignored():
    horizon = 8
    terminated, truncated = _flags(horizon, 2)
    terminated[2, 0] = True  # world 0 falls on its third step
    truncated[-1, :] = True  # world 1 times out; world 0's second episode also hits the limit
    com_error = np.zeros((horizon, 2, 3))
    com_error[:3, 0, 2] = 0.3  # alive steps of world 0
    com_error[3:, 0, :] = 100.0  # after the auto-reset: a new episode, not counted
    com_error[:, 1, 0] = -0.1
    summary = summarize_episodes(com_error, terminated, truncated)
    outcome = first_episode_outcome(terminated, truncated)
    assert outcome.length.tolist() == [3, 8]
    assert outcome.fell.tolist() == [True, False] and outcome.timed_out.tolist() == [False, True]
    np.testing.assert_allclose(
        com_abs_deviation(com_error, alive_mask(outcome.length, horizon)), [[0.0, 0.0, 0.3], [0.1, 0.0, 0.0]]
    )
    assert summary.successes == 1 and summary.falls == 1 and summary.success_rate == 0.5
    assert summary.mean_episode_length == 5.5
    np.testing.assert_allclose(summary.com_abs_dev_mean, [0.05, 0.0, 0.15])
    # sample std (ddof=1) of two episodes
    np.testing.assert_allclose(summary.com_abs_dev_std, [np.std([0.0, 0.1], ddof=1), 0.0, np.std([0.3, 0.0], ddof=1)])


def test_termination_and_truncation_on_the_same_step_counts_as_a_fall():
    terminated, truncated = _flags(4, 1)
    terminated[3, 0] = truncated[3, 0] = True
    outcome = first_episode_outcome(terminated, truncated)
    assert outcome.fell.tolist() == [True] and outcome.timed_out.tolist() == [False]


def test_incomplete_episode_is_refused_unless_allowed():
    terminated, truncated = _flags(5, 2)
    truncated[4, 0] = True
    com_error = np.ones((5, 2, 3))
    with pytest.raises(ValueError, match=r"episodes \[1\].*did not end"):
        summarize_episodes(com_error, terminated, truncated)
    summary = summarize_episodes(com_error, terminated, truncated, allow_incomplete=True)
    assert summary.successes == 1 and summary.falls == 0 and summary.mean_episode_length == 5


def test_wilson_interval_at_zero_and_full_success_is_one_sided_and_nondegenerate():
    z = 1.959963984540054
    n = 300
    assert wilson_interval(0, n) == (0.0, pytest.approx(z * z / (n + z * z), rel=1e-12))
    low, high = wilson_interval(n, n)
    assert high == 1.0 and low == pytest.approx(n / (n + z * z), rel=1e-12)
    assert 0.98 < low < 1.0


def test_wilson_interval_matches_textbook_value():
    # 81 of 263 (Wilson 1927 style example; closed form of the score interval).
    low, high = wilson_interval(81, 263)
    z, n, p = 1.959963984540054, 263, 81 / 263
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert (low, high) == (pytest.approx(centre - half), pytest.approx(centre + half))
    assert low < p < high
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(5, 4)
    with pytest.raises(ValueError, match="trials"):
        wilson_interval(0, 0)


def test_difference_interval_matches_newcombes_published_method_10():
    # Newcombe (1998), Statistics in Medicine 17:873, Table II, method 10 (hybrid score), to his 4 decimals
    for (a, n_a, b, n_b), expected in {
        (56, 70, 48, 80): (0.0524, 0.3339),
        (9, 10, 3, 10): (0.1705, 0.8090),
        (5, 56, 0, 29): (-0.0381, 0.1926),
        (10, 10, 0, 10): (0.6075, 1.0000),
    }.items():
        low, high = difference_interval(a, n_a, b, n_b)
        assert (round(low, 4), round(high, 4)) == expected, (a, n_a, b, n_b)
    low, high = difference_interval(30, 300, 30, 300)  # equal proportions: symmetric about 0
    assert low == pytest.approx(-high) and low < 0 < high
    with pytest.raises(ValueError, match="trials"):
        difference_interval(1, 2, 0, 0)


def test_rmp_choice_fractions_count_only_alive_steps():
    horizon = 4
    alive = np.ones((horizon, 1), bool)
    alive[2:, 0] = False
    choice = np.zeros((horizon, 1, 4), np.int64)
    choice[0, 0] = [1, 1, 0, 0]
    choice[1, 0] = [1, 0, 0, 1]
    choice[2:, 0] = 1  # dead steps
    fractions = rmp_choice_fractions(choice, alive)
    np.testing.assert_allclose(fractions, [[0, 1], [0.5, 0.5], [1, 0], [0.5, 0.5]])
    with pytest.raises(ValueError, match="indices"):
        rmp_choice_fractions(choice + 1, alive)


def test_torch_inputs_give_the_same_summary_as_numpy():
    rng = np.random.default_rng(0)
    horizon, num_worlds = 12, 5
    com_error = rng.normal(size=(horizon, num_worlds, 3))
    terminated, truncated = _flags(horizon, num_worlds)
    terminated[rng.integers(0, horizon, num_worlds), np.arange(num_worlds)] = True
    truncated[-1] = True
    choice = rng.integers(0, 2, (horizon, num_worlds, 4))
    from_numpy = summarize_episodes(com_error, terminated, truncated, choice)
    from_torch = summarize_episodes(
        torch.from_numpy(com_error).float(),
        torch.from_numpy(terminated),
        torch.from_numpy(truncated),
        torch.from_numpy(choice),
    )
    np.testing.assert_allclose(from_torch.com_abs_dev_mean, from_numpy.com_abs_dev_mean, rtol=1e-6)
    np.testing.assert_allclose(from_torch.rmp_choice_per_leg, from_numpy.rmp_choice_per_leg)
    assert from_torch.successes == from_numpy.successes


def test_bad_shapes_and_nan_are_reported_by_name():
    terminated, truncated = _flags(3, 2)
    with pytest.raises(ValueError, match="truncated"):
        first_episode_outcome(terminated, truncated[:, :1])
    with pytest.raises(ValueError, match="com_error"):
        com_abs_deviation(np.zeros((3, 2)), np.ones((3, 2), bool))
    bad = np.zeros((3, 2, 3))
    bad[1, 1, 0] = np.nan
    with pytest.raises(ValueError, match=r"non-finite.*\[1\]"):
        com_abs_deviation(bad, np.ones((3, 2), bool))
