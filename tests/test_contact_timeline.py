"""tools/contact_timeline.py: penalised-leg contact by episode second, for one episode per world."""

import json

import numpy as np
import pytest


@pytest.fixture(scope="module")
def tool(load_tool):
    return load_tool("contact_timeline")


def test_shares_count_alive_worlds_only_and_the_tail_shares_start_at_each_second(tool):
    steps, worlds = 4, 2  # two "seconds" of two steps each
    contact = np.zeros((steps, worlds, 4), dtype=bool)
    contact[0, :, 0] = True  # second 0: both worlds' LF down on the first step
    contact[2, 1, 3] = True  # second 1: world 1's RH down once
    contact[3, 1, 2] = True  # LH is not penalised: never counted
    alive = np.ones((steps, worlds), dtype=bool)
    alive[2:, 0] = False  # world 0 ended after second 0
    contact[3, 0, 0] = True  # ... so its later contact is not counted
    result = tool.timeline(contact, alive, legs=[0, 1, 3], steps_per_second=2)
    first, second = result["by_second"]
    assert first["alive_worlds"] == 2 and first["penalised_any"] == pytest.approx(2 / 4)
    assert second["alive_worlds"] == 1 and second["penalised_any"] == pytest.approx(1 / 2)
    assert first["per_leg"] == pytest.approx([2 / 4, 0.0, 0.0]) and second["per_leg"] == pytest.approx([0.0, 0.0, 0.5])
    assert result["penalised_any"] == pytest.approx(3 / 6)
    assert [row["penalised_any"] for row in result["from_second"]] == pytest.approx([3 / 6, 1 / 2])


def test_a_standing_robot_on_walk1_keeps_its_penalised_legs_down_once_it_has_landed(tool, tmp_path):
    out = tmp_path / "timeline.json"
    assert tool.main([str(out), "--policy", "zero", "--task", "walk1", "--worlds", "2", "--seconds", "1.2"]) == 0
    record = json.loads(out.read_text())
    assert record["penalised_legs"] == ["LF", "RF", "RH"] and record["worlds"] == 2 and record["falls"] == 0
    first, second = record["by_second"]
    assert 0.8 <= first["penalised_any"] < 1.0  # the spawn's short drop: feet in the air for the first steps
    assert second["penalised_any"] == 1.0 and second["per_leg"] == [1.0, 1.0, 1.0] and second["alive_worlds"] == 2


def test_bad_input_exits_2_before_any_rollout(tool, tmp_path, capsys):
    existing = tmp_path / "kept.json"
    existing.write_text("{}")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint")
    for argv, message in (
        ([str(existing), "--policy", "zero"], "exists"),
        ([str(tmp_path / "a.json"), "--policy", "zero", "--worlds", "0"], "--worlds must be >= 1"),
        ([str(tmp_path / "a.json"), "--checkpoint", str(tmp_path / "none.pt")], "no checkpoint"),
        ([str(tmp_path / "a.json"), "--policy", "zero", "--task", "walk4"], "no penalised leg"),
        ([str(tmp_path / "a.json"), "--checkpoint", str(garbage)], "garbage.pt"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            tool.main(argv)
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert existing.read_text() == "{}" and not (tmp_path / "a.json").exists()
