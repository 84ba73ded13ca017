"""One rank of a data-parallel toy-env run; tests/test_learn_distributed.py starts two with torchrun.

    torchrun --standalone --nproc_per_node=2 tests/distributed_toy_worker.py OUT_DIR

Every rank trains ToyTeamEnv (its own seed, so its own worlds) for ITERATIONS iterations ("straight"), then
trains the same for SPLIT_AT iterations, checkpoints, resumes in a fresh Runner and finishes ("resumed"), checks
that a checkpoint refuses ranks whose parameters were made to differ, and that a stop asked of one rank stops both
("stopped"). It writes OUT_DIR/rank<R>.pt.
"""

import sys
from pathlib import Path

import torch
import torch.distributed as dist

sys.path.insert(0, str(Path(__file__).parent))
from toy_env import ToyTeamEnv  # noqa: E402

from warp_quad.learn.config import LearnerConfig, TrainConfig  # noqa: E402
from warp_quad.learn.distributed import RankGroup, end_rank_process, flat_parameters  # noqa: E402
from warp_quad.learn.runner import Runner  # noqa: E402

NUM_ENVS, STEPS, ITERATIONS, SPLIT_AT = 8, 8, 3, 2
TIMING = ("wall_time", "samples_per_s", "rollout_time", "update_time")


def toy_config(run_dir: Path, num_envs: int = NUM_ENVS) -> TrainConfig:
    return TrainConfig(
        env={"task": {"name": "walk4"}, "device": "cpu", "num_envs": num_envs, "seed": 3},
        run={"method": "ours", "max_samples": 10**6, "run_dir": str(run_dir), "progress": False, "episode_window": 16},
        learner=LearnerConfig(
            num_steps_per_env=STEPS,
            num_learning_epochs=2,
            num_mini_batches=2,
            actor_hidden_dims=[32, 32],
            critic_hidden_dims=[32, 32],
        ),
    )


def learner_snapshot(runner: Runner) -> dict:
    policy = runner.policy
    return {
        "flat": flat_parameters(policy, runner.alg.value_normalizer),
        "obs_count": float(policy.obs_normalizer.count),
        "state_count": float(policy.state_normalizer.count),
        "value_debiasing": float(runner.alg.value_normalizer.debiasing_term),
        "learning_rate": runner.alg.learning_rate,
        "iteration": runner.iteration,
        "samples": runner.samples,
    }


def without_timing(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in TIMING}


def main(out_dir: Path) -> None:
    ranks = RankGroup.from_environment("cpu")
    assert ranks is not None and ranks.world_size == 2, "start two processes with torchrun"

    def runner(name: str) -> Runner:
        return Runner(ToyTeamEnv(num_envs=NUM_ENVS, seed=100 + ranks.rank), toy_config(out_dir / name), ranks=ranks)

    straight = runner("straight")
    first_obs = straight.obs.clone()
    straight_rows = [without_timing(straight.iterate()) for _ in range(ITERATIONS)]

    split = runner("split")
    for _ in range(SPLIT_AT):
        split.iterate()
    split.save(out_dir / "split.pt")
    dist.barrier()  # rank 0 has written the file
    resumed = runner("resumed")
    resumed.load(out_dir / "split.pt")
    resumed_rows = [without_timing(resumed.iterate()) for _ in range(ITERATIONS - SPLIT_AT)]
    resumed_snapshot = learner_snapshot(resumed)

    if ranks.rank == 1:
        with torch.no_grad():
            next(resumed.policy.actor.parameters()).add_(1e-3)
    try:
        resumed.save(out_dir / "must_not_be_written.pt")
        refused = ""
    except RuntimeError as e:
        refused = str(e)

    # a stop asked of rank 1 alone (its Ctrl-C) stops both ranks at the same iteration, with a checkpoint
    stopped = runner("stopped")
    stopped.iterate()
    if ranks.rank == 1:
        stopped.request_stop("SIGINT")
    stopped.learn(max_samples=10**6)

    torch.save(
        {
            "stopped": {"iteration": stopped.iteration, "reason": stopped.stop_reason},
            "first_obs": first_obs,
            "straight": learner_snapshot(straight),
            "straight_rows": straight_rows,
            "resumed": resumed_snapshot,
            "resumed_rows": resumed_rows,
            "refused": refused,
        },
        out_dir / f"rank{ranks.rank}.pt",
    )
    ranks.close()


if __name__ == "__main__":
    main(Path(sys.argv[1]))
    end_rank_process(0)  # as warp_quad.train's ranks end: gloo can abort a rank in Python's finalisation
