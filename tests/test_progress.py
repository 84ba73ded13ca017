"""Progress bars of the rollouts: counted in control steps, shown on stderr, hidden by --no-progress."""

import pytest

from warp_quad import evaluate as evaluate_cli
from warp_quad.eval.progress import StepProgress


def test_step_progress_counts_steps_and_skips_ahead_but_never_back():
    with StepProgress(100, "test", enabled=True) as bar:
        bar.step()
        bar.step(4)
        assert bar.bar.n == 5
        bar.skip_to(50)  # a batch whose worlds all ended early
        bar.skip_to(20)
        assert bar.bar.n == 50


@pytest.mark.parametrize("hidden", [False, True])
def test_evaluate_shows_its_bar_on_stderr_unless_told_not_to(hidden, tmp_path, capsys):
    argv = [
        "--policy",
        "zero",
        "--episodes",
        "2",
        "--episode-seconds",
        "0.1",
        "--device",
        "cpu",
        "--out",
        str(tmp_path / "eval.json"),
    ] + (["--no-progress"] if hidden else [])
    assert evaluate_cli.main(argv) == 0
    captured = capsys.readouterr()
    assert ("evaluate walk4/zero" in captured.err) is not hidden
    assert captured.out.strip().splitlines()[-1] == f"written {tmp_path / 'eval.json'}"
