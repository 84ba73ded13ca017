"""python -m warp_quad.train: bad flags and checkpoints give clear errors; each method runs and writes its run dir."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from warp_quad.train import build_parser, main
from warp_quad.utils.provenance import git_revision

sys.path.insert(0, str(Path(__file__).parent))
from test_bad_inputs import TINY  # noqa: E402  (the shared tiny real run)


def _error(capsys, argv):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    return capsys.readouterr().err


def _returned_error(capsys, argv):
    assert main(argv) == 2
    return capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--task", "walk5"], ["walk5", "walk4", "walk3", "walk2", "walk1"]),
        (["--method", "sac"], ["sac", "ours", "mappo", "ppo"]),
        (["--num-envs", "-3"], ["--num-envs", "positive integer", "-3"]),
        (["--num-envs", "0"], ["--num-envs", "positive integer"]),
        (["--max-samples", "-5"], ["--max-samples", "positive integer"]),
        (["--max-samples=-1e6"], ["--max-samples", "positive integer"]),
        (["--max-samples", "lots"], ["--max-samples", "lots"]),
        (["--seed", "-1"], ["--seed", "non-negative"]),
        (["--device", "gpu"], ["--device", "'cpu'", "cuda:N", "gpu"]),
        (["--bogus-flag"], ["unrecognized arguments", "--bogus-flag"]),
    ],
)
def test_bad_flags_name_the_value_and_the_allowed_ones(capsys, argv, expected):
    err = _error(capsys, argv)
    for text in expected:
        assert text in err


@pytest.mark.parametrize(
    "override, expected",
    [
        ("learner.gama=0.9", ["learner.gama", "gamma"]),
        ("learner.schedule=cosine", ["learner.schedule", "adaptive", "fixed", "cosine"]),
        ("learner.num_mini_batches=-2", ["num_mini_batches", "positive integer"]),
        ("learner.actor_hidden_dims=[0]", ["actor_hidden_dims", "positive integers"]),
        ("no_equals_sign", ["key=value"]),
        ("colour=red", ["colour", "learner.<field>"]),
        ("run.method=ppo", ["--method ours", "run.method='ppo'", "disagree"]),
        ("env.action.mode=offsets", ["env.action.mode", "ours"]),
    ],
)
def test_bad_overrides_give_clear_errors(capsys, override, expected):
    err = _returned_error(capsys, ["--device", "cpu", "--method", "ours", override])
    for text in expected:
        assert text in err


def test_a_setting_goes_by_its_flag_its_section_key_or_its_flat_spelling_and_they_must_agree(capsys):
    from warp_quad.learn.launch import resolve_config

    parser = build_parser()
    for argv in (["--num-envs", "3"], ["env.num_envs=3"], ["num_envs=3"], ["--num-envs", "3", "env.num_envs=3e0"]):
        cfg = resolve_config(parser.parse_intermixed_args(["--device", "cpu", *argv]))
        assert cfg.env.num_envs == 3
    cfg = resolve_config(parser.parse_intermixed_args(["--device", "cpu", "run.max_samples=2e3", "task=walk3"]))
    assert (cfg.run.max_samples, cfg.env.task.name, cfg.env.task.penalised_legs) == (2000, "walk3", ("LF",))
    err = _returned_error(capsys, ["--device", "cpu", "--num-envs", "2", "env.num_envs=3"])
    assert "--num-envs 2 and the override env.num_envs=3 disagree" in err and len(err.strip().splitlines()) == 1


def test_missing_checkpoint_and_config_files(capsys, tmp_path):
    err = _returned_error(capsys, ["--resume", str(tmp_path / "missing.pt")])
    assert "missing.pt" in err and "does not exist" in err
    err = _returned_error(capsys, ["--config", str(tmp_path / "missing.yaml")])
    assert "missing.yaml" in err and "does not exist" in err


def test_corrupt_checkpoint_is_reported(capsys, tmp_path):
    bad = tmp_path / "corrupt.pt"
    bad.write_bytes(b"\x00\x01 definitely not a checkpoint")
    err = _returned_error(capsys, ["--resume", str(bad)])
    assert "corrupt.pt" in err and "corrupt" in err


def test_config_file_with_unknown_key(capsys, tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("learner:\n  epochs: 3\n")
    err = _returned_error(capsys, ["--config", str(path)])
    assert "learner.epochs" in err and "num_learning_epochs" in err


def test_help_lists_tasks_methods_and_examples():
    out = subprocess.run(
        [sys.executable, "-m", "warp_quad.train", "--help"], capture_output=True, text=True, check=True
    ).stdout
    for text in ("walk4", "walk1", "ours", "mappo", "ppo", "--resume", "key=value", "--device cpu"):
        assert text in out


# ------------------------------------------------------------------------------------------------ real env


@pytest.mark.parametrize("method", ["ours", "mappo", "ppo"])
def test_cli_runs_each_method_and_writes_its_run_dir(method, tmp_path, capsys):
    run_dir = tmp_path / method
    assert main(["--task", "walk4", "--method", method, "--run-dir", str(run_dir), *TINY]) == 0
    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert config["run"]["method"] == method and config["env"]["num_envs"] == 2
    assert config["env"]["randomization"]["enabled"] is False and config["env"]["action"]["mode"] == (
        "ours" if method == "ours" else "offsets"
    )
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["iteration"]) for r in rows] == [1, 2] and [int(r["samples"]) for r in rows] == [8, 16]
    assert {"reward_gap", "reward_angle", "reward_contact_penalty", "kl", "samples_per_s"} <= set(rows[0])
    assert ("rmp_frac_target" in rows[0] and "rmp_frac_collision_LF" in rows[0]) == (method == "ours")
    assert list(run_dir.glob("events.out.tfevents.*"))
    assert (run_dir / "checkpoints" / "latest.pt").exists() and (run_dir / "checkpoints" / "iter_000002.pt").exists()
    info = yaml.safe_load((run_dir / "run_info.yaml").read_text())
    assert info["learner_agents"] == (1 if method == "ppo" else 4) and info["appended_agent_id"] is False
    assert info["code_revision"] == git_revision()  # the code that trained it

    # resume one more iteration in the same run dir
    assert main(["--resume", str(run_dir / "checkpoints" / "latest.pt"), "--max-samples", "24", "--no-progress"]) == 0
    with open(run_dir / "metrics.csv", newline="") as f:
        assert [int(r["iteration"]) for r in csv.DictReader(f)] == [1, 2, 3]
    assert "resuming" in capsys.readouterr().err


def test_cli_resume_continues_bit_exactly_on_the_real_env(tmp_path):
    import torch

    straight, split = tmp_path / "straight", tmp_path / "split"
    assert main(["--method", "ours", "--run-dir", str(straight), *TINY]) == 0  # 2 iterations
    assert main(["--method", "ours", "--run-dir", str(split), *TINY, "--max-samples", "8"]) == 0  # 1 iteration
    assert main(["--resume", str(split / "checkpoints" / "latest.pt"), "--max-samples", "16", "--no-progress"]) == 0

    timing = {"wall_time", "samples_per_s", "rollout_time", "update_time"}

    def rows(run_dir):
        with open(run_dir / "metrics.csv", newline="") as f:
            return [{k: v for k, v in r.items() if k not in timing} for r in csv.DictReader(f)]

    assert rows(straight) == rows(split)
    a = torch.load(straight / "checkpoints" / "latest.pt", weights_only=True)["algorithm"]["policy"]
    b = torch.load(split / "checkpoints" / "latest.pt", weights_only=True)["algorithm"]["policy"]
    assert all(torch.equal(a[k], b[k]) for k in a)
