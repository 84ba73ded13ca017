"""The learner solves the cooperative toy environment (tests/toy_env.py) on the CPU in seconds."""

import math
import sys
from pathlib import Path

import pytest

from warp_quad.learn.config import LearnerConfig, TrainConfig
from warp_quad.learn.runner import Runner

sys.path.insert(0, str(Path(__file__).parent))
from toy_env import ToyTeamEnv  # noqa: E402

NUM_ENVS, STEPS = 32, 16
MAX_ITERATIONS = 80  # the runs below solve it in ~15-40 iterations (0.1-0.3 s each on 2 cores)


def toy_config(method: str, tmp_path, **learner) -> TrainConfig:
    return TrainConfig(
        env={"task": {"name": "walk4"}, "device": "cpu", "num_envs": NUM_ENVS, "seed": 0},
        run={
            "method": method,
            "max_samples": NUM_ENVS * STEPS * MAX_ITERATIONS,
            "run_dir": str(tmp_path / method),
            "progress": False,
            "episode_window": 32,
        },
        learner=LearnerConfig(
            num_steps_per_env=STEPS, actor_hidden_dims=[64, 64], critic_hidden_dims=[64, 64], **learner
        ),
    )


def train_until_solved(runner: Runner, need_choice: bool) -> tuple[bool, list[dict]]:
    """Iterate until 3 consecutive iterations have every finished episode time out (no team failure)
    and, for the hybrid method, >= 90% right choices."""
    rows, streak = [], 0
    for _ in range(MAX_ITERATIONS):
        row = runner.iterate()
        rows.append(row)
        choice_accuracy = row["reward_choice"] / (0.5 * 4) if need_choice else 1.0
        solved = row["success_fraction"] >= 0.95 and row["mean_episode_length"] >= 39.0 and choice_accuracy >= 0.9
        streak = streak + 1 if solved else 0
        if streak == 3:
            return True, rows
    return False, rows


@pytest.mark.parametrize(
    "method, learner",
    [
        ("ours", {}),
        # four actors of their own on the toy's 512 samples per iteration: in 4 mini-batches of 128 the adaptive
        # rule's KL estimate keeps the learning rate near its floor (1e-5) and the run needs 70-80+ iterations
        # (with or without the continuous entropy bonus); in one mini-batch it stays near 1e-3 and solves in ~60
        ("ours", {"share_actor_parameters": False, "num_mini_batches": 1}),
        ("mappo", {}),
        ("ppo", {}),
        ("mappo", {"reward_mode": "agent"}),
    ],
    ids=["ours-shared", "ours-per-agent", "mappo", "ppo", "mappo-agent-reward"],
)
def test_learner_solves_toy_team_task(method, learner, tmp_path):
    runner = Runner(ToyTeamEnv(num_envs=NUM_ENVS, seed=0), toy_config(method, tmp_path, **learner))
    solved, rows = train_until_solved(runner, need_choice=(method == "ours"))
    first = rows[0]
    summary = [
        (r["iteration"], round(r["mean_episode_length"], 1), round(r.get("reward_choice", 0.0), 2)) for r in rows[::5]
    ]
    assert solved, f"{method} {learner} did not solve the toy task in {MAX_ITERATIONS} iterations: {summary}"
    # a random policy fails early: learning really happened
    assert first["mean_episode_length"] < 20.0 and not math.isnan(first["mean_episode_length"])


def test_nan_from_the_environment_stops_training_with_a_clear_error(tmp_path):
    env = ToyTeamEnv(num_envs=NUM_ENVS, seed=0)
    runner = Runner(env, toy_config("mappo", tmp_path))
    original_step = env.step

    def step_with_nan_reward(actions):
        out = original_step(actions)
        env.reward[1, 2] = float("nan")
        return out

    env.step = step_with_nan_reward
    with pytest.raises(FloatingPointError, match="NaN or infinite rewards"):
        runner.iterate()


def test_a_run_logs_its_decaying_continuous_entropy_bonus(tmp_path):
    per_iteration = NUM_ENVS * STEPS
    cfg = toy_config("ours", tmp_path, entropy_coef_continuous=0.01, entropy_decay_samples=4 * per_iteration)
    runner = Runner(ToyTeamEnv(num_envs=NUM_ENVS), cfg)
    weights = [runner.iterate()["entropy_coef_continuous"] for _ in range(5)]
    assert weights == pytest.approx([0.0075, 0.005, 0.0025, 0.0, 0.0])  # after 1..5 iterations of the 4 it decays over
    plain = Runner(ToyTeamEnv(num_envs=NUM_ENVS), toy_config("ours", tmp_path / "plain"))
    assert "entropy_coef_continuous" not in plain.iterate()  # a constant bonus adds no column
