"""tools/reproduce.py: committed policies evaluated again with another seed, and the test that says they reproduce."""

import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
COMMITTED = ROOT / "results" / "gpu_h100_2026-12-23" / "table1" / "walk3_ours_seed0"


@pytest.fixture(scope="module")
def reproduce(load_tool):
    return load_tool("reproduce")


def test_the_two_proportion_test_against_hand_computed_values(reproduce):
    assert reproduce.two_proportion_p(300, 300, 300, 300) == 1.0  # both at 100 %: nothing to test
    assert reproduce.two_proportion_p(50, 100, 60, 100) == pytest.approx(0.1552, abs=1e-4)  # z = -1.4213
    assert reproduce.two_proportion_p(290, 300, 200, 300) < 1e-10


def _committed_run(results: Path, name: str, successes: int, episodes: int = 2) -> Path:
    run = results / "table1" / name
    (run / "eval").mkdir(parents=True)
    shutil.copy2(COMMITTED / "policy.pt", run / "policy.pt")
    record = json.loads((COMMITTED / "eval" / "final_seed0.json").read_text())
    record["episodes"] = episodes
    record["success"] = {"count": successes, "rate": successes / episodes, "ci95": [0.0, 1.0], "interval": "wilson"}
    (run / "eval" / "final_seed0.json").write_text(json.dumps(record))
    return run


def test_each_committed_policy_is_evaluated_again_and_judged(reproduce, tmp_path, capsys):
    results = tmp_path / "results"
    _committed_run(results, "walk3_ours_seed0", successes=2)  # 0.2 s episodes: every robot is still up
    _committed_run(results, "walk3_ours_seed1", successes=0)  # a record the policy cannot reproduce
    argv = [str(results), "--device", "cpu", "--episode-seconds", "0.2"]
    assert reproduce.main(argv) == 1
    again = json.loads((results / "reproduce" / "table1" / "walk3_ours_seed0_seed1.json").read_text())
    assert again["seed"] == 1 and again["episodes"] == 2 and again["task"] == "walk3"
    table = (results / "reproduce" / "reproduce.md").read_text()
    rows = {line.split(" | ")[0].lstrip("| "): line for line in table.splitlines() if line.startswith("| table1/")}
    assert rows["table1/walk3_ours_seed0"].endswith("| yes |")
    assert rows["table1/walk3_ours_seed1"].endswith("| **no** |")
    stamp = (results / "reproduce" / "table1" / "walk3_ours_seed0_seed1.json").stat().st_mtime_ns
    capsys.readouterr()
    assert reproduce.main(argv) == 1  # a second call keeps the evaluations it has
    assert "evaluate table1/" not in capsys.readouterr().out
    assert (results / "reproduce" / "table1" / "walk3_ours_seed0_seed1.json").stat().st_mtime_ns == stamp


def test_bad_input_is_one_line_and_exit_2(reproduce, tmp_path):
    with pytest.raises(SystemExit) as missing:
        reproduce.main([str(tmp_path / "nowhere")])
    assert missing.value.code == 2
    with pytest.raises(SystemExit) as empty:
        reproduce.main([str(tmp_path)])
    assert empty.value.code == 2
    _committed_run(tmp_path, "walk3_ours_seed0", successes=2)
    with pytest.raises(SystemExit) as same_seed:
        reproduce.main([str(tmp_path), "--seed", "0"])
    assert same_seed.value.code == 2


if __name__ == "__main__":
    sys.exit(pytest.main([__file__]))
