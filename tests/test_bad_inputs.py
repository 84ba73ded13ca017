"""Bad inputs to the commands and the env API: a one-line error naming the problem, exit status 2, nothing written.

Most cases fail before an environment is built; the few that need a checkpoint share one tiny real run.
"""

import random

import pytest
import torch

from warp_quad import evaluate as evaluate_cli
from warp_quad import export_usd, report, train
from warp_quad.env.config import ActionConfig, ConfigError, EnvConfig, SimConfig
from warp_quad.eval import session as evaluate_session
from warp_quad.usd import capture as usd_capture

TINY = [
    "--device",
    "cpu",
    "--num-envs",
    "2",
    "--max-samples",
    "16",
    "--seed",
    "0",
    "--no-progress",
    "learner.num_steps_per_env=4",
    "learner.num_mini_batches=2",
    "learner.num_learning_epochs=1",
    "learner.actor_hidden_dims=[16]",
    "learner.critic_hidden_dims=[16]",
    "env.randomization.enabled=false",
]
COMMANDS = {"train": train.main, "evaluate": evaluate_cli.main, "export_usd": export_usd.main}


def _exit_code(main, argv) -> int:
    """The exit status of a command, whether argparse exits or main returns."""
    try:
        return main(argv)
    except SystemExit as exit_info:
        return exit_info.code


def _one_line_error(capsys, main, argv) -> str:
    assert _exit_code(main, argv) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1 or err.splitlines()[0].startswith("usage:"), err
    return err


def _tree(path):
    return sorted(str(p.relative_to(path)) for p in path.rglob("*"))


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """A real 2-iteration run (2 worlds, 16 samples); tests copy it before changing anything."""
    run_dir = tmp_path_factory.mktemp("trained") / "run"
    assert train.main(["--run-dir", str(run_dir), *TINY]) == 0
    return run_dir


# ------------------------------------------------------------------------------------------ train: values


def test_max_samples_too_large_for_any_count(capsys):
    err = _one_line_error(capsys, train.main, ["--max-samples", "1e400"])
    assert "--max-samples" in err and "1e400" in err and "2**63" in err


def test_config_that_is_binary_or_a_directory(capsys, tmp_path):
    binary = tmp_path / "model.bin"
    binary.write_bytes(bytes(range(256)) * 4)
    err = _one_line_error(capsys, train.main, ["--config", str(binary)])
    assert "model.bin" in err and "not a text file" in err
    err = _one_line_error(capsys, train.main, ["--config", str(tmp_path)])
    assert "is a directory" in err and "does not exist" not in err


@pytest.mark.parametrize(
    "override, expected",
    [
        ("learning_rate=.inf", ["learner.learning_rate", "finite", "inf"]),
        ("learner.max_grad_norm=.nan", ["learner.max_grad_norm", "nan"]),
        ("learner.entropy_coef_discrete=.inf", ["learner.entropy_coef_discrete", "finite"]),
        ("num_mini_batches=1000000", ["num_mini_batches=1000000", "num_envs * num_steps_per_env", "2 * 4 = 8"]),
    ],
)
def test_learner_values_that_fail_only_in_training_are_refused_before_it(capsys, tmp_path, override, expected):
    run_dir = tmp_path / "run"
    err = _one_line_error(capsys, train.main, [*TINY, "--run-dir", str(run_dir), override])
    for text in expected:
        assert text in err
    assert not run_dir.exists()


def test_run_dir_that_is_a_file_or_cannot_be_created(capsys, tmp_path):
    existing = tmp_path / "notes.txt"
    existing.write_text("mine")
    err = _one_line_error(capsys, train.main, [*TINY, "--run-dir", str(existing)])
    assert "notes.txt" in err and "is a file" in err
    err = _one_line_error(capsys, train.main, [*TINY, "--run-dir", str(existing / "run")])
    assert "cannot be created" in err and "is a file, not a directory" in err
    assert existing.read_text() == "mine" and _tree(tmp_path) == ["notes.txt"]


# ------------------------------------------------------------------------------------ not-a-checkpoint files


def _not_checkpoints(tmp_path):
    yaml_file = tmp_path / "config.yaml"
    yaml_file.write_text("task: walk4\nmethod: ours\n")
    text_file = tmp_path / "notes.txt"
    text_file.write_text("just some words\n")
    random_bytes = tmp_path / "random.pt"
    random_bytes.write_bytes(b"\x80" + random.Random(0).randbytes(4095))  # a pickle protocol byte first: torch reads it
    pickled_object = tmp_path / "object.pt"
    torch.save({"config": ConfigError("not a tensor")}, pickled_object)  # torch's hint would be weights_only=False
    return {"yaml": yaml_file, "text": text_file, "random bytes": random_bytes, "pickled object": pickled_object}


@pytest.mark.parametrize("command", COMMANDS)
def test_files_that_are_not_checkpoints_get_one_line_without_torch_hints(capsys, tmp_path, command):
    flag = "--resume" if command == "train" else "--checkpoint"
    out = [] if command == "train" else ["--out", str(tmp_path / "out" / "result.usda")]
    for kind, path in _not_checkpoints(tmp_path).items():
        err = _one_line_error(capsys, COMMANDS[command], [flag, str(path), "--device", "cpu", *out])
        assert str(path) in err, kind
        assert "corrupt" in err or "not written by warp_quad" in err, kind
        assert "weights_only" not in err and "IndexError" not in err, kind
    assert not (tmp_path / "out").exists()


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
@pytest.mark.parametrize("command", ["evaluate", "export_usd"])
def test_cuda_device_on_a_cpu_machine_is_named_as_such(capsys, trained_run, command):
    err = _one_line_error(
        capsys,
        COMMANDS[command],
        ["--checkpoint", str(trained_run / "checkpoints" / "latest.pt"), "--device", "cuda:0"],
    )
    assert "cuda:0" in err and "no CUDA device" in err and "corrupt" not in err


# ------------------------------------------------------------------------------------------ output paths


def _no_rollout(monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("the rollout ran before the output path was checked")

    monkeypatch.setattr(evaluate_session, "evaluate", fail)
    monkeypatch.setattr(usd_capture, "make_eval_env", fail)


@pytest.mark.parametrize("command", ["evaluate", "export_usd"])
def test_output_paths_are_checked_before_the_rollout(capsys, monkeypatch, tmp_path, command):
    _no_rollout(monkeypatch)
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    name = "eval.json" if command == "evaluate" else "gait.usda"
    cases = [(tmp_path, "is a directory"), (blocker / name, "is a file, not a directory")]
    for out, message in cases:
        err = _one_line_error(capsys, COMMANDS[command], ["--policy", "zero", "--device", "cpu", "--out", str(out)])
        assert message in err and str(out) in err
        assert "unknown USD extension" not in err and ".tmp" not in err
    assert _tree(tmp_path) == ["a_file"]


def test_export_spacing_must_be_finite(capsys, monkeypatch, tmp_path):
    _no_rollout(monkeypatch)
    for value in ("nan", "inf", "-inf"):
        err = _one_line_error(
            capsys,
            export_usd.main,
            ["--policy", "zero", "--device", "cpu", f"--spacing={value}", "--out", str(tmp_path / "gait.usda")],
        )
        assert "--spacing" in err and "finite" in err
    with pytest.raises(ValueError, match="spacing"):
        export_usd.export(
            None,
            tmp_path / "gait.usda",
            device="cpu",
            seconds=1.0,
            envs=1,
            seed=0,
            randomize=False,
            spacing=float("nan"),
        )


def test_report_out_that_is_a_file(capsys, tmp_path):
    existing = tmp_path / "report.md"
    existing.write_text("keep me")
    err = _one_line_error(capsys, report.main, ["--runs", str(tmp_path), "--out", str(existing)])
    assert "report.md" in err and "is a file, expected a directory" in err
    assert existing.read_text() == "keep me"


# ------------------------------------------------------------------------------------------ env API


def test_env_config_takes_plain_mappings_for_its_sections():
    cfg = EnvConfig(
        num_envs=2,
        action={"mode": "ours", "rmp_clip": 0.25},
        sim={"decimation": 2},
        task={"name": "walk2"},
        randomization={"enabled": False},
    )
    assert isinstance(cfg.action, ActionConfig) and cfg.action.mode == "ours" and cfg.action.rmp_clip == 0.25
    assert isinstance(cfg.sim, SimConfig) and cfg.sim.decimation == 2 and cfg.sim.dt == SimConfig().dt
    assert cfg.task.name == "walk2" and cfg.task.target_height == 0.75 and cfg.randomization.enabled is False
    with pytest.raises(TypeError, match="action must be an instance of ActionConfig or a mapping"):
        EnvConfig(action="ours")
    with pytest.raises(ConfigError, match="unknown key 'sim.dtt' for SimConfig"):
        EnvConfig(sim={"dtt": 0.01})


@pytest.mark.parametrize("seed", [-1, 2**31, 1.5, True])
def test_env_seed_out_of_range_is_named(seed):
    with pytest.raises(ConfigError, match=r"seed must be an integer in \[0, 2\*\*31\)"):
        EnvConfig(seed=seed)


def test_quadruped_env_accepts_mapping_sections():
    from warp_quad.env import QuadrupedEnv

    env = QuadrupedEnv(num_envs=1, device="cpu", action={"mode": "ours"}, sim={"decimation": 2})
    assert env.action_layer.uses_choice and env.control_dt == pytest.approx(2 * env.cfg.sim.dt)
    with pytest.raises(ConfigError, match="seed"):
        QuadrupedEnv(num_envs=1, device="cpu", seed=-1)


def test_env_api_hides_the_warp_module_log_unless_asked(monkeypatch):
    import warp as wp

    from warp_quad.env import QuadrupedEnv
    from warp_quad.utils.warp_log import SHOW_LOG_VARIABLE, quiet_warp_module_log

    previous = wp.config.log_level
    try:
        wp.config.log_level = wp.LOG_INFO
        monkeypatch.setenv(SHOW_LOG_VARIABLE, "1")
        quiet_warp_module_log()
        assert wp.config.log_level == wp.LOG_INFO
        monkeypatch.delenv(SHOW_LOG_VARIABLE)
        QuadrupedEnv(num_envs=1, device="cpu")
        assert wp.config.log_level >= wp.LOG_WARNING
    finally:
        wp.config.log_level = previous


@pytest.mark.parametrize(
    "row, message",
    [
        ("16,inf", "mean_episode_length must be a finite length"),
        ("16,-3", "mean_episode_length must be a finite length >= 0"),
        ("16,1e30", "mean_episode_length 1e+30 exceeds the 8 control steps each of the 2 worlds"),
        ("inf,4", "samples must be a finite count"),
    ],
)
def test_report_refuses_training_csvs_no_run_can_produce(capsys, tmp_path, row, message):
    run = tmp_path / "runs" / "walk4_ours_seed0"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text("task: walk4\nmethod: ours\nseed: 0\nnum_envs: 2\n")
    (run / "metrics.csv").write_text(f"samples,mean_episode_length\n8,3\n{row}\n")
    err = _one_line_error(capsys, report.main, ["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")])
    assert f"metrics.csv:3: {message}" in err
    assert not (tmp_path / "out").exists()
