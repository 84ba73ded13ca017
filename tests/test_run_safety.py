"""No run is lost: new runs never overwrite one, resumes never write into another run, signals end with a checkpoint."""

import csv
import os
import re
import shutil
import signal
import sys
from pathlib import Path

import pytest
import torch

from warp_quad import train
from warp_quad.learn.checkpoint import load_checkpoint
from warp_quad.learn.config import LearnerConfig, TrainConfig
from warp_quad.learn.run_dir import RunDirError
from warp_quad.learn.runner import Runner

sys.path.insert(0, str(Path(__file__).parent))
from test_bad_inputs import TINY, trained_run  # noqa: E402,F401  (the shared tiny real run)
from toy_env import ToyTeamEnv  # noqa: E402

DEAD_PID = 2**31 - 2  # above any pid_max


def _iterations(run_dir):
    with open(run_dir / "metrics.csv", newline="") as f:
        return [int(r["iteration"]) for r in csv.DictReader(f)]


def _snapshot(run_dir):
    return {str(p.relative_to(run_dir)): p.read_bytes() for p in sorted(run_dir.rglob("*")) if p.is_file()}


@pytest.fixture
def run_copy(trained_run, tmp_path):  # noqa: F811
    copy = tmp_path / "run"
    shutil.copytree(trained_run, copy)
    return copy


def test_new_run_into_an_existing_run_is_refused_and_says_how_to_go_on(capsys, run_copy):
    before = _snapshot(run_copy)
    assert train.main(["--run-dir", str(run_copy), *TINY]) == 2
    err = capsys.readouterr().err
    assert "already holds a run" in err and f"--resume {run_copy / 'checkpoints' / 'latest.pt'}" in err
    assert "--run-dir NEW_DIR" in err
    assert _snapshot(run_copy) == before


def test_the_default_command_twice_keeps_the_first_run(capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    assert train.main(TINY) == 0
    run_dir = tmp_path / "runs" / "walk4_ours_seed0"
    before = _snapshot(run_dir)
    assert train.main(TINY) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert _snapshot(run_dir) == before


def test_runner_itself_refuses_to_start_over_a_run(tmp_path):
    cfg = TrainConfig(
        env={"num_envs": 4},
        run={"max_samples": 16, "run_dir": str(tmp_path / "run"), "progress": False},
        learner=LearnerConfig(
            num_steps_per_env=4,
            num_mini_batches=2,
            num_learning_epochs=1,
            actor_hidden_dims=[8],
            critic_hidden_dims=[8],
        ),
    )
    Runner(ToyTeamEnv(num_envs=4), cfg).learn()
    with pytest.raises(RunDirError, match="already holds a run"):
        Runner(ToyTeamEnv(num_envs=4), cfg).learn()
    assert _iterations(tmp_path / "run") == [1]


def test_resume_outside_a_runs_checkpoints_dir_needs_its_own_run_dir(capsys, run_copy, tmp_path):
    loose = tmp_path / "loose.pt"
    shutil.copy(run_copy / "checkpoints" / "latest.pt", loose)
    before = _snapshot(run_copy)
    assert train.main(["--resume", str(loose), "--max-samples", "24", "--no-progress"]) == 2
    assert "not inside a run's checkpoints/ directory" in capsys.readouterr().err
    assert train.main(["--resume", str(loose), "--max-samples", "24", "--run-dir", str(run_copy)]) == 2
    assert "holds another run" in capsys.readouterr().err
    assert _snapshot(run_copy) == before
    continued = tmp_path / "continued"
    capsys.readouterr()
    assert (
        train.main(["--resume", str(loose), "--max-samples", "24", "--run-dir", str(continued), "--no-progress"]) == 0
    )
    assert _iterations(continued) == [3] and _snapshot(run_copy) == before
    captured = capsys.readouterr()  # where the run's time went besides its iterations, in its log
    assert re.search(r"worlds built in [0-9.]+ s, the learner in [0-9.]+ s", captured.err)
    assert re.search(r"1 checkpoint written in [0-9.]+ s; results in", captured.out)


def test_resume_at_or_past_max_samples_says_there_is_nothing_to_do(capsys, run_copy):
    before = _snapshot(run_copy)
    latest = run_copy / "checkpoints" / "latest.pt"
    for extra in ([], ["--max-samples", "16"], ["--max-samples", "8"]):
        assert train.main(["--resume", str(latest), *extra]) == 0
        err = capsys.readouterr().err
        assert "nothing to do" in err and "16 samples" in err and "larger --max-samples" in err
    assert _snapshot(run_copy) == before


def test_resume_with_the_original_command_line_is_accepted(capsys, run_copy):
    latest = run_copy / "checkpoints" / "latest.pt"
    original = ["--run-dir", str(run_copy), *TINY]
    assert train.main([*original, "--resume", str(latest), "--max-samples", "24"]) == 0
    assert _iterations(run_copy) == [1, 2, 3]
    assert "resuming" in capsys.readouterr().err


def test_resume_refuses_each_changed_value_naming_the_checkpoints(capsys, run_copy):
    latest = run_copy / "checkpoints" / "latest.pt"
    before = _snapshot(run_copy)
    argv = [
        "--resume",
        str(latest),
        "--max-samples",
        "24",
        "--num-envs",
        "2",
        "--seed",
        "5",
        "--task",
        "walk2",
        "learner.gamma=0.9",
        "env.sim.decimation=4",
        "learner.num_steps_per_env=4",
    ]
    assert train.main(argv) == 2
    err = capsys.readouterr().err
    assert "--seed 5 (checkpoint: 0)" in err and "--task walk2 (checkpoint: 'walk4')" in err
    assert "learner.gamma=0.9 (checkpoint: 0.99)" in err
    listed = err.split("changes it:")[1].split("; drop these")[0]
    for same in ("--num-envs", "num_steps_per_env", "decimation", "max_samples"):  # equal values are not named
        assert same not in listed
    assert _snapshot(run_copy) == before


def _flat_layout(config: dict) -> dict:
    """A sectioned config as the code before the env / learner / run sections stored it: the run's fields at the
    top, env holding only the changes to EnvConfig's defaults (here: randomisation off)."""
    env, run = config["env"], config["run"]
    return {
        "task": env["task"]["name"],
        "method": run["method"],
        "device": env["device"],
        "num_envs": env["num_envs"],
        "max_samples": run["max_samples"],
        "seed": env["seed"],
        "run_dir": run["run_dir"],
        "progress": run["progress"],
        "episode_window": run["episode_window"],
        "torch_threads": run["torch_threads"],
        "env": {"randomization": {"enabled": env["randomization"]["enabled"]}},
        "learner": config["learner"],
    }


def test_a_checkpoint_of_the_flat_layout_resumes_bit_exactly(capsys, run_copy, tmp_path):
    from warp_quad.learn.checkpoint import save_checkpoint

    latest = run_copy / "checkpoints" / "latest.pt"
    straight = tmp_path / "straight"
    shutil.copytree(run_copy, straight)
    payload = load_checkpoint(latest)
    payload["config"] = _flat_layout(payload["config"])
    save_checkpoint(latest, {key: value for key, value in payload.items() if key != "format"})
    for run_dir in (run_copy, straight):
        argv = ["--resume", str(run_dir / "checkpoints" / "latest.pt"), "--max-samples", "24", "--no-progress"]
        assert train.main([*argv, "--num-envs", "2"]) == 0  # the flags of the original command line still agree
    timing = {"wall_time", "samples_per_s", "rollout_time", "update_time"}

    def rows(run_dir):
        with open(run_dir / "metrics.csv", newline="") as f:
            return [{k: v for k, v in r.items() if k not in timing} for r in csv.DictReader(f)]

    assert len(rows(run_copy)) == 3 and rows(run_copy) == rows(straight)
    assert load_checkpoint(latest)["config"]["run"]["method"] == "ours"  # it goes on in the sectioned layout


def test_a_committed_config_yaml_of_the_flat_layout_repeats_its_run_with_config():
    from warp_quad.learn.launch import resolve_config
    from warp_quad.utils.config import load_yaml

    committed = Path(__file__).resolve().parents[1] / "results/cpu_learner_2026-12-17/walk4_ours_seed0/config.yaml"
    flat = load_yaml(committed)
    assert "num_envs" in flat and "run" not in flat  # written before the sections (docs/RESULTS.md: --config it)
    cfg = resolve_config(train.build_parser().parse_intermixed_args(["--config", str(committed), "--run-dir", "x"]))
    assert (cfg.env.task.name, cfg.run.method, cfg.env.device, cfg.env.num_envs) == ("walk4", "ours", "cpu", 128)
    assert (cfg.env.seed, cfg.run.max_samples, cfg.run.run_dir) == (flat["seed"], flat["max_samples"], "x")
    assert {key: getattr(cfg.learner, key) for key in flat["learner"]} == flat["learner"]


def test_resume_refuses_a_changed_environment_setting(capsys, run_copy):
    latest = run_copy / "checkpoints" / "latest.pt"
    assert train.main(["--resume", str(latest), "--max-samples", "24", "env.sim.decimation=2"]) == 2
    assert "env.sim.decimation=2 (checkpoint: 4)" in capsys.readouterr().err


def test_orphaned_temp_files_of_a_killed_run_are_removed_on_resume(run_copy):
    checkpoints = run_copy / "checkpoints"
    orphans = [
        checkpoints / f".iter_000004.pt.{DEAD_PID}.tmp",
        checkpoints / f".latest.{DEAD_PID}.k2j3l_x.tmp.pt",
        run_copy / f".config.{DEAD_PID}.a1b2c3.tmp.yaml",
    ]
    live = checkpoints / f".iter_000004.pt.{os.getppid()}.tmp"  # a running process's file stays
    for path in (*orphans, live):
        path.write_bytes(b"half a checkpoint")
    with pytest.warns(UserWarning, match="left behind by a killed training process"):
        assert train.main(["--resume", str(checkpoints / "latest.pt"), "--max-samples", "24", "--no-progress"]) == 0
    assert not any(p.exists() for p in orphans) and live.exists()


def _signal_during_iteration(monkeypatch, signals, at_iteration=1):
    real_iterate = Runner.iterate

    def iterate(self):
        if self.iteration + 1 == at_iteration:
            for sig in signals:
                os.kill(os.getpid(), sig)
        return real_iterate(self)

    monkeypatch.setattr(Runner, "iterate", iterate)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_iteration_with_a_checkpoint_and_closed_logs(capsys, monkeypatch, tmp_path, sig):
    run_dir = tmp_path / "run"
    _signal_during_iteration(monkeypatch, [sig], at_iteration=1)
    handler_before = signal.getsignal(sig)
    argv = ["--run-dir", str(run_dir), *TINY, "--max-samples", "40"]
    assert train.main(argv) == 128 + sig
    err = capsys.readouterr().err
    assert f"stopped by {signal.Signals(sig).name} at iteration 1" in err and "--resume" in err
    assert signal.getsignal(sig) is handler_before
    assert _iterations(run_dir) == [1]
    assert load_checkpoint(run_dir / "checkpoints" / "latest.pt")["samples"] == 8
    assert (run_dir / "checkpoints" / "iter_000001.pt").is_file()
    monkeypatch.undo()
    assert train.main([*argv, "--resume", str(run_dir / "checkpoints" / "latest.pt")]) == 0
    assert _iterations(run_dir) == [1, 2, 3, 4, 5]


def test_a_second_ctrl_c_aborts_without_writing_a_checkpoint(capsys, monkeypatch, tmp_path):
    run_dir = tmp_path / "run"
    _signal_during_iteration(monkeypatch, [signal.SIGINT, signal.SIGINT], at_iteration=2)
    assert (
        train.main(["--run-dir", str(run_dir), *TINY, "--max-samples", "40", "learner.save_interval=1"])
        == 128 + signal.SIGINT
    )
    assert "aborted during iteration 2" in capsys.readouterr().err
    assert _iterations(run_dir) == [1]
    assert load_checkpoint(run_dir / "checkpoints" / "latest.pt")["iteration"] == 1
    assert not list(run_dir.rglob("*.tmp"))
    assert torch.load(run_dir / "checkpoints" / "iter_000001.pt", weights_only=True)["iteration"] == 1
