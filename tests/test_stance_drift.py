"""tools/stance_drift.py: the standing robot's trunk height and joint drift under a physics setting."""

import json

import pytest


@pytest.fixture(scope="module")
def stance(load_tool):
    return load_tool("stance_drift")


def test_the_default_friction_holds_the_stance_and_a_soft_one_lets_it_sink(stance, tmp_path):
    rows = {}
    for name, env in (("default", []), ("soft", ["--env", "sim.impratio=1"])):
        out = tmp_path / f"{name}.json"
        assert stance.main([*env, "--seconds", "4", "--worlds", "1", "--out", str(out)]) == 0
        record = json.loads(out.read_text())
        assert [row["seconds"] for row in record["rows"]] == [1.0, 4.0]
        assert record["rows"][0]["joint_drift_rad"]["max"] == 0.0  # drift counts from the first second
        rows[name] = record["rows"][-1]
    default, soft = rows["default"], rows["soft"]
    assert 0.45 < default["trunk_height_m"]["mean"] < 0.6 and default["joint_drift_rad"]["max"] < 0.02
    # impratio 1 lets the feet slip outwards: the trunk sinks centimetres in seconds (measured: 2.5 cm by 4 s)
    assert soft["trunk_height_m"]["mean"] < default["trunk_height_m"]["mean"] - 0.01
    assert soft["joint_drift_rad"]["max"] > 2 * default["joint_drift_rad"]["max"]


def test_bad_input_and_an_existing_file_exit_2(stance, tmp_path, capsys):
    taken = tmp_path / "taken.json"
    taken.write_text("{}")
    for argv, message in (
        (["--seconds", "25"], "below the episode's 20 s"),
        (["--seconds", "0.5"], "must be above 1"),
        (["--env", "sim.cone=round"], "cone"),
        (["--worlds", "0"], "--worlds must be >= 1"),
        (["--out", str(taken)], "exists: choose a new file"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            stance.main(argv)
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert taken.read_text() == "{}"
