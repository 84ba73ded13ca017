"""A user's files are never replaced or corrupted, and every error comes before the work (issue 20).

Outputs: an existing file needs --overwrite; the input checkpoint, a run directory's files, a checkpoint and a file of
another kind are never written over; places that cannot be written are found first, named by the user's path.
Inputs: a file of the wrong kind is named with the kind it is and the kind the flag needs. Numbers as people write
them (1e-4) are floats. Sizes that cannot fit are refused before allocating. Ctrl-C / SIGTERM: one line, 130 / 143.
Report: evaluations off the paper's protocol are marked. Each case checks the user's files stay byte-identical.
"""

import json
import os
import shutil
import signal
import sys
from pathlib import Path

import pytest

from warp_quad import evaluate as evaluate_cli
from warp_quad import export_policy, export_usd, play, report, train
from warp_quad.eval import report as report_tables
from warp_quad.eval import session as evaluate_session
from warp_quad.learn import launch
from warp_quad.usd import capture as usd_capture
from warp_quad.usd import session as usd_session
from warp_quad.utils import file_kinds
from warp_quad.utils.file_kinds import file_kind

sys.path.insert(0, str(Path(__file__).parent))
from test_bad_inputs import TINY, trained_run  # noqa: E402,F401  (the shared tiny real run)
from test_report import _record, _write  # noqa: E402


def _exit(main, argv) -> int:
    try:
        return main(argv)
    except SystemExit as stop:
        return stop.code


def _one_line(capsys, main, argv, code=2) -> str:
    assert _exit(main, argv) == code
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def no_work(monkeypatch):
    """Every rollout, env and export fails the test: the refusals must come before them."""

    def fail(*args, **kwargs):
        raise AssertionError("work started before the arguments were checked")

    for module, name in [
        (evaluate_session, "evaluate"),
        (usd_session, "capture_stage"),
        (export_policy, "export_checkpoint"),
        (launch, "make_env"),
    ]:
        monkeypatch.setattr(module, name, fail)


@pytest.fixture
def files(trained_run, tmp_path):  # noqa: F811
    """A copy of the tiny run, an exported policy and one file of each other kind the project writes."""
    run = tmp_path / "run"
    shutil.copytree(trained_run, run)
    assert (
        export_policy.main(
            ["--checkpoint", str(run / "checkpoints" / "latest.pt"), "--out", str(tmp_path / "policy.pt")]
        )
        == 0
    )
    (tmp_path / "policy.onnx").write_bytes(b"\x08\x07\x12\x07pytorch")  # an ONNX ModelProto starts with ir_version
    _write(tmp_path / "eval.json", _record())
    (tmp_path / "gait.usda").write_text("#usda 1.0\n")
    (tmp_path / "notes.json").write_text('{"mine": true}\n')
    return {
        "run": run,
        "latest": run / "checkpoints" / "latest.pt",
        "policy": tmp_path / "policy.pt",
        "onnx": tmp_path / "policy.onnx",
        "eval": tmp_path / "eval.json",
        "usd": tmp_path / "gait.usda",
        "notes": tmp_path / "notes.json",
    }


# ------------------------------------------------------------------------------------------------ kinds of file


def test_every_written_file_says_what_it_is(files, tmp_path):
    from warp_quad.eval.record import SCHEMA
    from warp_quad.export.metadata import TORCHSCRIPT_EXTRA_FILE
    from warp_quad.learn.checkpoint import CHECKPOINT_FORMAT
    from warp_quad.learn.checkpoint import export_policy as policy_only
    from warp_quad.playback.mujoco_play import SCHEMA as SIM2SIM

    assert CHECKPOINT_FORMAT.encode().startswith(file_kinds.CHECKPOINT_MARKER)
    assert TORCHSCRIPT_EXTRA_FILE == file_kinds.TORCHSCRIPT_METADATA
    assert SCHEMA.startswith(file_kinds.EVALUATION_SCHEMA) and SIM2SIM.startswith(file_kinds.SIM2SIM_SCHEMA)
    assert file_kind(files["latest"]) == file_kinds.TRAINING_CHECKPOINT
    assert file_kind(policy_only(files["latest"], tmp_path / "slim.pt")) == file_kinds.POLICY_CHECKPOINT
    assert file_kind(files["policy"]) == file_kinds.EXPORTED_TORCHSCRIPT
    assert file_kind(files["eval"]) == file_kinds.EVALUATION_JSON
    assert file_kind(files["usd"]) == file_kinds.USD_STAGE
    assert file_kind(files["notes"]) is None and file_kind(files["run"] / "config.yaml") is None


@pytest.mark.parametrize(
    "main, argv, got, needs",
    [
        (train.main, ["--resume", "eval"], "an evaluation JSON", "--resume needs a training checkpoint"),
        (
            train.main,
            ["--resume", "policy"],
            "an exported policy (TorchScript)",
            "--resume needs a training checkpoint",
        ),
        (train.main, ["--config", "latest"], "a training checkpoint", "--config needs a YAML config"),
        (
            export_policy.main,
            ["--checkpoint", "policy", "--out", "OUT/p.onnx"],
            "an exported policy (TorchScript)",
            "--checkpoint needs a training checkpoint",
        ),
        (
            evaluate_cli.main,
            ["--checkpoint", "onnx", "--out", "OUT/e.json"],
            "an exported policy (ONNX)",
            "needs a training checkpoint or an exported TorchScript policy",
        ),
        (export_usd.main, ["--checkpoint", "usd", "--out", "OUT/g.usda"], "a USD stage", "needs a training checkpoint"),
        (
            report.main,
            ["--runs", "policy", "--out", "OUT"],
            "an exported policy",
            "needs run directories or evaluation",
        ),
    ],
)
def test_a_file_of_the_wrong_kind_is_named_with_the_kind_it_needs(
    capsys, files, tmp_path, no_work, main, argv, got, needs
):
    argv = [str(files[a]) if a in files else a.replace("OUT", str(tmp_path / "out")) for a in argv]
    before = _snapshot(tmp_path)
    err = _one_line(capsys, main, argv + ([] if main in (report.main, export_policy.main) else ["--device", "cpu"]))
    assert got in err and needs in err
    assert _snapshot(tmp_path) == before


def test_the_library_loader_names_the_kind_too(files):
    from warp_quad.learn.checkpoint import CheckpointError, load_checkpoint

    with pytest.raises(CheckpointError, match="is an evaluation JSON, not a training checkpoint"):
        load_checkpoint(files["eval"])


def test_format_flag_and_suffix_must_agree(capsys, files, tmp_path, no_work):
    for argv, message in [
        (["--format", "onnx", "--out", "p.pt"], "--format onnx but --out"),
        (["--format", "torchscript", "--out", "p.onnx"], "has the suffix of onnx"),
        (["--format", "torchscript", "--out", "p.bin"], "--format torchscript is not written as"),
        (["--out", "p"], "cannot tell the format"),
    ]:
        argv = [a if a.startswith("-") or a in ("onnx", "torchscript") else str(tmp_path / "out" / a) for a in argv]
        assert message in _one_line(capsys, export_policy.main, ["--checkpoint", str(files["latest"]), *argv])
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------------------------------ outputs


def test_an_output_is_never_the_input_checkpoint_or_a_run_file_flag_or_not(capsys, files, no_work):
    run, latest = files["run"], files["latest"]
    before = _snapshot(run)
    for overwrite in ([], ["--overwrite"]):
        for main, out in [
            (evaluate_cli.main, latest),
            (evaluate_cli.main, run / "metrics.csv"),
            (export_policy.main, latest),
            (export_policy.main, run / "checkpoints" / "policy.pt"),
            (export_usd.main, run / "config.yaml"),
            (evaluate_cli.main, run / "run_info.yaml"),
        ]:
            err = _one_line(capsys, main, ["--checkpoint", str(latest), "--out", str(out), *overwrite])
            assert str(out) in err and ("input" in err or "files of the run directory" in err), err
    assert _snapshot(run) == before


def test_an_existing_output_needs_overwrite_and_a_file_of_another_kind_is_never_replaced(
    capsys, files, tmp_path, no_work
):
    shutil.copy(files["latest"], tmp_path / "x.json")  # a checkpoint named .json
    zero = ["--policy", "zero", "--device", "cpu", "--out"]
    before = _snapshot(tmp_path)
    for main, argv, message in [
        (evaluate_cli.main, [*zero, files["notes"]], "exists; pass --overwrite"),
        (export_usd.main, [*zero, files["usd"]], "exists; pass --overwrite"),
        (export_policy.main, ["--checkpoint", files["latest"], "--out", files["policy"]], "exists; pass --overwrite"),
        (evaluate_cli.main, [*zero, tmp_path / "x.json", "--overwrite"], "is a training checkpoint and this command"),
        (
            play.main,
            ["--engine", "mujoco", *zero, files["eval"], "--overwrite"],
            "is an evaluation JSON and this command writes a sim-to-sim JSON",
        ),
    ]:
        assert message in _one_line(capsys, main, [str(a) for a in argv])
    assert _snapshot(tmp_path) == before


def test_overwrite_replaces_an_existing_output_of_the_same_kind(capsys, tmp_path):
    out = tmp_path / "eval.json"
    argv = [
        "--policy",
        "zero",
        "--device",
        "cpu",
        "--episodes",
        "1",
        "--episode-seconds",
        "0.1",
        "--no-progress",
        "--out",
        str(out),
    ]
    assert evaluate_cli.main(argv) == 0
    first = out.read_bytes()
    assert "exists; pass --overwrite" in _one_line(capsys, evaluate_cli.main, argv)
    assert out.read_bytes() == first
    assert evaluate_cli.main([*argv, "--overwrite"]) == 0 and json.loads(out.read_text())["episodes"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval.json"]


def test_places_that_cannot_be_written_are_found_before_the_work_and_named_by_the_users_path(
    capsys, files, tmp_path, no_work
):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    unwritable = Path("/proc/warp_quad_test/out.json")  # no file can be made in /proc, not even by root
    for main, argv, out in [
        (export_policy.main, ["--checkpoint", str(files["latest"])], blocker / "p.pt"),
        (evaluate_cli.main, ["--policy", "zero", "--device", "cpu"], unwritable),
        (play.main, ["--policy", "zero", "--device", "cpu", "--engine", "mujoco"], unwritable),
    ]:
        err = _one_line(capsys, main, [*argv, "--out", str(out)])
        assert str(out) in err and "cannot be created" in err and ".tmp" not in err, err
    from warp_quad.utils.atomic_io import OutputPathError, write_json_atomic

    with pytest.raises(OutputPathError, match=r"cannot write '/proc/warp_quad\.json'"):
        write_json_atomic("/proc/warp_quad.json", {})


def test_report_writes_all_its_files_or_none_and_needs_overwrite(capsys, tmp_path):
    _write(tmp_path / "runs" / "a.json", _record())
    out = tmp_path / "out"
    argv = ["--runs", str(tmp_path / "runs"), "--out", str(out)]
    assert report.main(argv) == 0
    before = _snapshot(out)
    assert "table1.md' exists; pass --overwrite" in _one_line(capsys, report.main, argv)
    assert _snapshot(out) == before
    assert report.main([*argv, "--overwrite"]) == 0


# ----------------------------------------------------------------------------------------------------- numbers


def test_numbers_as_people_write_them_are_floats(tmp_path):
    from warp_quad.mpc.config import apply_overrides, for_device

    config = tmp_path / "c.yaml"
    config.write_text("learner:\n  learning_rate: 3e-4\n  max_grad_norm: 2E0\nmax_samples: 2E3\n")
    args = train.build_parser().parse_intermixed_args(
        [
            "--config",
            str(config),
            "--device",
            "cpu",
            "learner.entropy_coef_discrete=1e-3",
            "env.randomization.gain_scale_range=[5e-1, 1.5]",
        ]
    )
    cfg = train.resolve_config(args)
    assert cfg.learner.learning_rate == 3e-4 and cfg.learner.max_grad_norm == 2.0 and cfg.run.max_samples == 2000
    assert cfg.learner.entropy_coef_discrete == 1e-3 and cfg.env.randomization.gain_scale_range == (0.5, 1.5)
    args = train.build_parser().parse_intermixed_args(["learner.learning_rate=1e-4", "--device", "cpu"])
    assert train.resolve_config(args).learner.learning_rate == 1e-4
    assert apply_overrides(for_device("cpu"), ["noise=1e-1", "samples=1e1"]).noise == 0.1
    with pytest.raises(ValueError, match="learning_rate must be > 0 and finite, got inf"):
        train.resolve_config(train.build_parser().parse_intermixed_args(["learning_rate=1e400", "--device", "cpu"]))


# ------------------------------------------------------------------------------------------------------- sizes


@pytest.mark.parametrize(
    "main, argv, what",
    [
        (train.main, ["--num-envs", "1e9"], "--num-envs 1000000000 needs about"),
        (evaluate_cli.main, ["--policy", "zero", "--episodes", "1000000000"], "--episodes 1000000000"),
        (evaluate_cli.main, ["--policy", "zero", "--episode-seconds", "1e12"], "--episode-seconds 1e+12"),
        (export_usd.main, ["--policy", "zero", "--seconds", "1e9"], "--seconds 1e+09 with --envs 1 needs about"),
        (export_usd.main, ["--policy", "zero", "--envs", "100000000"], "--envs 100000000 needs about"),
        (play.main, ["--policy", "zero", "--seconds", "1e7", "--video", "OUT.gif"], "--seconds 1e+07 with --envs 1"),
    ],
)
def test_sizes_that_cannot_fit_are_refused_before_allocating_with_the_estimate(
    capsys, monkeypatch, tmp_path, no_work, main, argv, what
):
    monkeypatch.chdir(tmp_path)
    err = _one_line(capsys, main, [a.replace("OUT", "clip") for a in argv] + ["--device", "cpu"])
    assert what in err and "of memory on the host (estimate)" in err and "available" in err, err
    assert list(tmp_path.iterdir()) == []


def test_the_default_sizes_fit():
    from warp_quad.env.config import EnvConfig
    from warp_quad.learn.config import for_device
    from warp_quad.sizes import evaluate_bytes, train_bytes

    assert train_bytes(for_device("cpu"))["cpu"] < 64 * 2**20  # 128 worlds
    assert evaluate_bytes(EnvConfig(), episodes=300, batch_size=32, device="cpu")["cpu"] < 64 * 2**20
    assert set(train_bytes(for_device("cuda:0"))) == {"cuda:0", "cpu"}


# -------------------------------------------------------------------------------------------------- interrupts


@pytest.fixture
def sigint_raises():
    """Python's own SIGINT handler, also where pytest started with SIGINT ignored (a shell's background job)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_or_sigterm_ends_with_one_line_and_no_partial_output(capsys, monkeypatch, tmp_path, sig, sigint_raises):
    from warp_quad.utils.atomic_io import atomic_path

    def interrupted_write(path, record):  # the signal arrives while the JSON is half written
        with atomic_path(path) as temp:
            temp.write_text('{"schema": ')
            os.kill(os.getpid(), sig)

    monkeypatch.setattr(evaluate_session, "write_json_atomic", interrupted_write)
    handler = signal.getsignal(signal.SIGTERM)
    err = _one_line(
        capsys,
        evaluate_cli.main,
        [
            "--policy",
            "zero",
            "--device",
            "cpu",
            "--episodes",
            "1",
            "--episode-seconds",
            "0.1",
            "--no-progress",
            "--out",
            str(tmp_path / "e.json"),
        ],
        code=128 + sig,
    )
    assert f"stopped by {signal.Signals(sig).name}" in err and "no output was written" in err
    assert list(tmp_path.iterdir()) == [] and signal.getsignal(signal.SIGTERM) is handler


# ------------------------------------------------------------------------------------------------------ report


def test_table1_marks_evaluations_off_the_papers_protocol():
    from warp_quad.eval.report import table1_markdown

    full = _record(task="walk4", episodes=300)
    full["extra"].update(episode_seconds_override=False)
    short = _record(task="walk3", episodes=300)
    short["extra"].update(episode_seconds_override=True, episode_seconds=2.0)
    few = _record(task="walk2", episodes=10)
    off = dict(_record(task="walk1", episodes=300), randomization=False)
    text = table1_markdown([(Path(f"{r['task']}.json"), r) for r in (full, short, few, off)])
    table = text.split("## Ours against the other methods")[0]  # Table 1 itself, before the comparisons
    on, off = table.split("## Domain randomisation off")

    def ours(section):  # task -> the "ours" cell
        return {
            line.split("|")[1].strip(): line.split("|")[2].strip()
            for line in section.splitlines()
            if line.startswith("| walk")
        }

    assert ours(on)["walk4"].endswith("(n=300)")  # the paper's protocol: unmarked
    assert ours(on)["walk3"].endswith(") *") and ours(on)["walk2"].endswith(") \u2020")
    assert ours(off)["walk1"].endswith(") \u2021")
    assert "not comparable with the paper's protocol" in text
    assert "- walk3 / ours (randomisation on): episode length changed (--episode-seconds) (walk3.json)" in text
    assert "walk4.json" not in table


def _send(sig):
    def work(*args, **kwargs):
        os.kill(os.getpid(), sig)
        raise AssertionError("the signal did not stop the command")

    return work


@pytest.mark.parametrize("command", ["train", "export_usd", "report"])
def test_ctrl_c_in_any_command_ends_with_one_line_and_leaves_nothing(
    capsys, monkeypatch, tmp_path, command, sigint_raises
):
    _write(tmp_path / "runs" / "a.json", _record())
    main, argv = {
        "train": (train.main, ["--run-dir", str(tmp_path / "new_run"), *TINY]),  # stopped while building the env
        "export_usd": (export_usd.main, ["--policy", "zero", "--device", "cpu", "--out", str(tmp_path / "g.usda")]),
        "report": (report.main, ["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]),
    }[command]
    target = {
        "train": (launch, "make_env"),
        "export_usd": (usd_capture, "capture"),
        "report": (report_tables, "table1_markdown"),
    }
    monkeypatch.setattr(*target[command], _send(signal.SIGINT))
    before = _snapshot(tmp_path)
    assert "stopped by SIGINT; no output was written" in _one_line(capsys, main, argv, code=130)
    assert _snapshot(tmp_path) == before and sorted(p.name for p in tmp_path.iterdir()) == ["runs"]
