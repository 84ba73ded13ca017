"""tools/solver_study.py: a policy evaluated with the physics solver capped, and the solver's iteration counts."""

import json
from pathlib import Path

import pytest

POLICY = Path(__file__).resolve().parent.parent / "results/gpu_h200_2026-12-21/std/walk4_ours-tanh-ent0_seed0/policy.pt"


@pytest.fixture(scope="module")
def study(load_tool):
    return load_tool("solver_study")


def test_the_study_caps_the_solver_and_counts_the_solves_at_the_cap(study, tmp_path):
    out = tmp_path / "study"
    settings = "10/10,1/1,10/10/1e3"
    argv = [str(POLICY), str(out), "--settings", settings, "--episodes", "1", "--episode-seconds", "0.1"]
    assert study.main([*argv, "--probe-worlds", "2", "--probe-seconds", "0.1"]) == 0
    rows = json.loads((out / "solver_study.json").read_text())["settings"]
    assert [(r["iterations"], r["ls_iterations"], r["solver_tolerance"]) for r in rows] == [
        (10, 10, 1e-6),
        (1, 1, 1e-6),
        (10, 10, 1e3),
    ]
    assert rows[2]["evaluation"] == "walk4_ours_solver10-10-tol1000_seed1.json"
    for row in rows:
        probe = row["probe"]
        assert probe["solves"] == 2 * 5 and sum(probe["histogram"]) == probe["solves"]
        assert len(probe["histogram"]) == row["iterations"] + 1
        record = json.loads((out / row["evaluation"]).read_text())
        assert record["task"] == "walk4" and record["episodes"] == 1
    assert rows[1]["probe"]["at_cap"] == 1.0  # one iteration is every solve's cap
    assert rows[0]["probe"]["mean"] > 1.0  # a walking robot's contacts need more than one at 10 / 10
    assert rows[2]["probe"]["mean"] == 1.0  # a tolerance this loose accepts the first iterate: the option acts


def test_bad_settings_and_an_existing_folder_exit_2(study, tmp_path, capsys):
    for argv, message in (
        ([str(POLICY), str(tmp_path / "a"), "--settings", "4-6"], "expected ITERATIONS/LS_ITERATIONS"),
        ([str(POLICY), str(tmp_path / "a"), "--settings", "4/6/0"], "the tolerance must be > 0"),
        ([str(POLICY), str(tmp_path / "a"), "--settings", "4/6/1/2"], "expected ITERATIONS/LS_ITERATIONS"),
        ([str(POLICY), str(tmp_path)], "exists: choose a new folder"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            study.main(argv)
        assert exit_info.value.code == 2 and message in capsys.readouterr().err


def test_env_items_reach_every_setting_and_bad_ones_exit_2_before_any_output(study, tmp_path, capsys):
    out = tmp_path / "study"
    # the pyramidal cone takes four rows per contact: the asset's worst case needs more than the default njmax
    env = ["--env", "task.episode_seconds=0.1", "--env", "sim.cone=pyramidal", "--env", "sim.njmax=640"]
    argv = [str(POLICY), str(out), "--settings", "10/10", "--episodes", "1", "--probe-worlds", "2", *env]
    assert study.main([*argv, "--probe-seconds", "0.1"]) == 0
    result = json.loads((out / "solver_study.json").read_text())
    assert result["env"] == env[1::2]
    record = json.loads((out / result["settings"][0]["evaluation"]).read_text())
    assert record["max_episode_length"] == 5  # the episode the env item set: 0.1 s of 0.02 s control steps
    with pytest.raises(SystemExit) as exit_info:
        study.main([str(POLICY), str(tmp_path / "b"), "--env", "sim.cone=round"])
    assert exit_info.value.code == 2 and "cone" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()
