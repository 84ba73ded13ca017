"""Data-parallel training (learn/distributed.py) with two gloo processes on the CPU, started by torchrun."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from warp_quad.learn.checkpoint import load_checkpoint
from warp_quad.learn.runner import Runner
from warp_quad.train import main

TESTS = Path(__file__).parent
REPO = TESTS.parent
sys.path.insert(0, str(TESTS))
import distributed_toy_worker as toy_worker  # noqa: E402
from toy_env import ToyTeamEnv  # noqa: E402

TIMING = {"wall_time", "samples_per_s", "rollout_time", "update_time"}


def torchrun(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """Two processes on this machine (--standalone: a free port), importing this checkout's warp_quad."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
        "OMP_NUM_THREADS": "1",
    }
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2", *args]
    done = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)
    rank_lines = "\n".join(line for line in done.stderr.splitlines() if line.startswith("[rank"))
    assert done.returncode == 0, (
        # the ranks' own output comes before torchrun's summary of ~2,000 characters: keep enough to show a crash
        f"torchrun failed ({done.returncode}):\n{done.stdout[-2000:]}\n{rank_lines[-6000:]}\n{done.stderr[-10000:]}"
    )
    return done


def csv_rows(run_dir: Path) -> list[dict]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(f)]


# ------------------------------------------------------------------------------------------------ toy env


@pytest.fixture(scope="module")
def toy_ranks(tmp_path_factory):
    out = tmp_path_factory.mktemp("toy_ranks")
    torchrun(str(TESTS / "distributed_toy_worker.py"), str(out))
    return [torch.load(out / f"rank{r}.pt", weights_only=False) for r in (0, 1)], out


def test_ranks_keep_bit_identical_parameters_and_statistics_on_their_own_worlds(toy_ranks):
    (rank0, rank1), _ = toy_ranks
    assert not torch.equal(rank0["first_obs"], rank1["first_obs"])  # each rank simulates its own worlds
    # 3 iterations x 2 epochs x 2 mini-batches of updates: parameters, normalisers and value normaliser agree bitwise
    assert torch.equal(rank0["straight"]["flat"], rank1["straight"]["flat"])
    assert rank0["straight"]["learning_rate"] == rank1["straight"]["learning_rate"]
    # every logged number is reduced over ranks, so both ranks computed the same rows
    assert rank0["straight_rows"] == rank1["straight_rows"]
    steps = toy_worker.STEPS * toy_worker.NUM_ENVS * 2
    assert [row["samples"] for row in rank0["straight_rows"]] == [steps, 2 * steps, 3 * steps]


def test_two_ranks_resume_bit_exactly_from_one_checkpoint(toy_ranks):
    (rank0, rank1), out = toy_ranks
    for rank in (rank0, rank1):
        assert torch.equal(rank["resumed"]["flat"], rank["straight"]["flat"])
        assert rank["resumed_rows"] == rank["straight_rows"][toy_worker.SPLIT_AT :]
    payload = torch.load(out / "split.pt", weights_only=True)
    assert payload["world_size"] == 2 and len(payload["rank_states"]) == 1


def test_checkpoint_refuses_ranks_whose_parameters_differ(toy_ranks):
    (rank0, rank1), out = toy_ranks
    assert "policies differ" in rank0["refused"] and "policies differ" in rank1["refused"]
    assert not (out / "must_not_be_written.pt").exists()


def test_a_stop_asked_of_one_rank_stops_every_rank_at_the_same_iteration(toy_ranks):
    (rank0, rank1), out = toy_ranks
    assert rank0["stopped"] == {"iteration": 1, "reason": "a stop request on another rank"}
    assert rank1["stopped"] == {"iteration": 1, "reason": "SIGINT"}
    assert torch.load(out / "stopped" / "checkpoints" / "latest.pt", weights_only=True)["iteration"] == 1


def test_two_ranks_of_n_worlds_count_like_one_process_of_2n_worlds(toy_ranks, tmp_path):
    (rank0, _), _ = toy_ranks
    single = Runner(
        ToyTeamEnv(num_envs=2 * toy_worker.NUM_ENVS, seed=100), toy_worker.toy_config(tmp_path, 2 * toy_worker.NUM_ENVS)
    )
    for _ in range(toy_worker.ITERATIONS):
        single.iterate()
    one_process = toy_worker.learner_snapshot(single)
    for key in ("iteration", "samples", "obs_count", "state_count", "value_debiasing"):
        assert rank0["straight"][key] == one_process[key], key


# ------------------------------------------------------------------------------------------------ real env

_TINY = [
    "--device",
    "cpu",
    "--seed",
    "0",
    "--no-progress",
    "learner.num_steps_per_env=4",
    "learner.num_mini_batches=2",
    "learner.num_learning_epochs=1",
    "learner.actor_hidden_dims=[16]",
    "learner.critic_hidden_dims=[16]",
]


def test_torchrun_trains_the_quadruped_like_one_process_of_all_the_worlds(tmp_path, capsys):
    two, one = tmp_path / "two", tmp_path / "one"
    trained = torchrun("-m", "warp_quad.train", "--num-envs", "2", "--max-samples", "32", "--run-dir", str(two), *_TINY)
    assert trained.stdout.count("32 samples over 2 processes") == 1  # rank 0 alone reports
    assert main(["--num-envs", "4", "--max-samples", "32", "--run-dir", str(one), *_TINY]) == 0

    assert [(r["iteration"], r["samples"]) for r in csv_rows(two)] == [("1", "16"), ("2", "32")]
    assert len(list(two.glob("events.out.tfevents.*"))) == 1  # rank 0 alone writes the run directory
    assert [(r["iteration"], r["samples"]) for r in csv_rows(one)] == [("1", "16"), ("2", "32")]
    ckpt_two = torch.load(two / "checkpoints" / "latest.pt", weights_only=True)
    ckpt_one = torch.load(one / "checkpoints" / "latest.pt", weights_only=True)
    assert ckpt_two["world_size"] == 2 and ckpt_one["world_size"] == 1
    for name in ("obs_normalizer.count", "state_normalizer.count"):
        assert torch.equal(ckpt_two["algorithm"]["policy"][name], ckpt_one["algorithm"]["policy"][name]), name
    assert torch.equal(
        ckpt_two["algorithm"]["value_normalizer"]["debiasing_term"],
        ckpt_one["algorithm"]["value_normalizer"]["debiasing_term"],
    )

    # rank r simulates worlds 2r, 2r+1 of the 4-world env: the same randomisation, and no two ranks alike
    envs_two = load_checkpoint(two / "checkpoints" / "latest.pt")
    rank_envs = [envs_two["env_state"], envs_two["rank_states"][0]["env_state"]]
    env_one = load_checkpoint(one / "checkpoints" / "latest.pt")["env_state"]
    # no episode has ended in 8 steps, so every world still holds the draws of its first episode
    assert all(env["buffer/episode_count"].max() == 1 for env in [*rank_envs, env_one])
    for name in ("buffer/joint_static_error", "buffer/stiffness_scale"):
        per_rank = [torch.from_numpy(env[name]) for env in rank_envs]
        assert not torch.equal(per_rank[0], per_rank[1]), name
        assert torch.equal(torch.cat(per_rank), torch.from_numpy(env_one[name])), name

    # another world size (the same one resumes bit-exactly: the toy-env tests above): the learner continues, the
    # worlds restart, and the warning says so
    other = tmp_path / "one_process"
    with pytest.warns(UserWarning, match="written by 2 process.*this run has 1.*not continue bit-exactly"):
        assert (
            main(
                [
                    "--resume",
                    str(two / "checkpoints" / "iter_000002.pt"),
                    "--max-samples",
                    "40",
                    "--run-dir",
                    str(other),
                    "--no-progress",
                ]
            )
            == 0
        )
    assert [(r["iteration"], r["samples"]) for r in csv_rows(other)] == [("3", "40")]


def test_incomplete_torchrun_environment_is_a_one_line_error(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("WORLD_SIZE", "2")
    for name in ("RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"):
        monkeypatch.delenv(name, raising=False)
    # a run directory of its own: the default one (runs/walk4_ours_seed0) may hold the quick start's run
    run_dir = str(tmp_path / "run")
    assert main(["--device", "cpu", "--num-envs", "2", "--max-samples", "8", "--run-dir", run_dir]) == 2
    err = capsys.readouterr().err
    assert "RANK" in err and "torchrun" in err and len(err.strip().splitlines()) == 1
