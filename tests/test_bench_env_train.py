"""`python -m warp_quad.bench env|train`: run tiny cases and write their JSON records (no timing asserts)."""

import json

import pytest

from warp_quad import bench


def test_bench_env_records_ours_and_bare_newton(tmp_path, capsys):
    out = tmp_path / "env.json"
    assert bench.main(["env", "--device", "cpu", "--num-envs", "2", "--steps", "2", "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["device"] == "cpu" and record["newton_version"] and "revision" in record["git"]
    (row,) = record["results"]
    assert row["num_envs"] == 2
    for key in ("bare_newton", "offsets", "ours"):
        assert row[key]["env_steps_per_s"] > 0
    assert row["ours"]["overhead_vs_bare"] == pytest.approx(
        row["bare_newton"]["env_steps_per_s"] / row["ours"]["env_steps_per_s"])
    assert "bare Newton" in capsys.readouterr().out


def test_bench_train_records_each_method(tmp_path):
    out = tmp_path / "train.json"
    assert bench.main(["train", "--device", "cpu", "--num-envs", "2", "--iterations", "1", "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["results"]
    assert [r["method"] for r in rows] == ["ours", "mappo", "ppo"]
    for r in rows:
        assert r["samples"] == r["iterations"] * 24 * 2 and 0 < r["rollout_fraction"] < 1
        assert r["training_over_stepping"] > 0


@pytest.mark.parametrize("argv, message", [
    (["env", "--device", "tpu"], "unknown device"),
    (["env", "--modes", "fast"], "unknown mode"),
    (["train", "--methods", "sac"], "unknown method"),
])
def test_bench_rejects_bad_arguments(argv, message):
    with pytest.raises(SystemExit, match=message):
        bench.main(argv)
