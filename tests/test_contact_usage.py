"""tools/contact_usage.py: the contacts and constraint rows each world uses, against candidate capacities."""

import json

import pytest


@pytest.fixture(scope="module")
def usage(load_tool):
    return load_tool("contact_usage")


def test_a_standing_robot_fills_four_feet_of_rows_and_the_caps_it_passes_are_counted(usage, tmp_path):
    out = tmp_path / "usage.json"
    argv = [str(out), "--policy", "zero", "--worlds", "2", "--seconds", "0.3", "--caps", "1/4,64/256"]
    assert usage.main(argv) == 0
    record = json.loads(out.read_text())
    assert record["world_steps"] == 2 * 15 and record["falls"] == 0
    rows = record["rows_per_world"]
    assert rows["quantiles"]["1"] == 12  # four feet on the ground, three rows each in the elliptic cone
    assert record["contacts_per_world"]["quantiles"]["1"] >= 4
    tight, loose = record["caps"]
    assert tight["nconmax"] == 1 and tight["steps_pool_overflow"] > 0 and tight["world_steps_rows_overflow"] > 0
    assert loose["steps_pool_overflow"] == 0 and loose["world_steps_rows_overflow"] == 0
    assert rows["above"]["4"] == tight["world_steps_rows_overflow"]


def test_bad_capacities_and_an_existing_file_exit_2_before_any_rollout(usage, tmp_path, capsys):
    existing = tmp_path / "kept.json"
    existing.write_text("{}")
    for argv, message in (
        ([str(tmp_path / "a.json"), "--policy", "zero", "--caps", "32"], "expected NCONMAX/NJMAX"),
        ([str(tmp_path / "a.json"), "--policy", "zero", "--caps", "0/128"], "must be >= 1"),
        ([str(tmp_path / "a.json"), "--policy", "zero", "--worlds", "0"], "--worlds must be >= 1"),
        ([str(existing), "--policy", "zero"], "exists"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            usage.main(argv)
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert existing.read_text() == "{}" and not (tmp_path / "a.json").exists()
