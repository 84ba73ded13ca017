"""Device-side episode statistics: the window of the last K finished episodes and per-iteration counts."""

import math

import torch

from warp_quad.learn.episodes import EpisodeTracker


def _step(tracker, reward, terminated, truncated):
    tracker.record_step(torch.tensor(reward), torch.tensor(terminated), torch.tensor(truncated))


def test_window_holds_the_last_k_finished_episodes():
    tracker = EpisodeTracker(num_envs=3, window=2, device="cpu")
    assert math.isnan(tracker.summary()["mean_episode_length"])
    F, T = False, True
    _step(tracker, [1.0, 1.0, 1.0], [F, F, F], [F, F, F])
    _step(tracker, [1.0, 2.0, 1.0], [F, T, F], [F, F, F])  # world 1 falls after 2 steps, return 3
    s = tracker.summary()
    assert (s["episodes_finished"], s["mean_episode_length"], s["mean_episode_return"], s["success_fraction"]) == (
        1,
        2,
        3,
        0,
    )
    assert s["termination_rate"] == 1 / 6
    _step(tracker, [1.0, 1.0, 1.0], [F, F, F], [T, F, T])  # worlds 0 and 2 time out after 3 steps, return 3
    s = tracker.summary()
    # window of 2: only the two time-outs remain
    assert (s["episodes_finished"], s["mean_episode_length"], s["success_fraction"], s["termination_rate"]) == (
        2,
        3,
        1,
        0,
    )
    _step(tracker, [5.0, 5.0, 5.0], [F, T, F], [F, T, F])  # world 1: fell at the time limit, length 2, return 6
    s = tracker.summary()
    assert s["mean_episode_length"] == 2.5 and s["success_fraction"] == 0.5 and s["mean_episode_return"] == 4.5
    assert tracker.length.tolist() == [1, 0, 1]


def test_state_round_trip():
    tracker = EpisodeTracker(num_envs=2, window=4, device="cpu")
    _step(tracker, [1.0, 2.0], [True, False], [False, False])
    copy = EpisodeTracker(num_envs=2, window=4, device="cpu")
    copy.load_state_dict(tracker.state_dict())
    assert copy.summary()["mean_episode_length"] == tracker.summary()["mean_episode_length"] == 1.0
    assert torch.equal(copy.team_return, tracker.team_return)
