"""`python -m warp_quad.bench rmp`: runs every case, writes the JSON record, Warp and torch agree.

No timing asserts."""

import json

import pytest

from warp_quad import bench
from warp_quad.bench.rmp import CASES, SCHEMA


def test_bench_rmp_writes_a_record_of_every_case(tmp_path, capsys):
    out = tmp_path / "rmp.json"
    rc = bench.main(
        ["rmp", "--device", "cpu", "--batch", "8,16", "--min-time", "0", "--torch-threads", "0", "--out", str(out)]
    )
    assert rc == 0
    record = json.loads(out.read_text())
    assert record["schema"] == SCHEMA and record["device"] == "cpu" and record["device_name"]
    assert record["warp_version"] and record["torch_version"] and "revision" in record["git"]
    rows = {(r["case"], r["legs"]) for r in record["results"]}
    assert rows == {(c, b) for c in CASES for b in (8, 16)}
    for r in record["results"]:
        assert r["warp_legs_per_s"] > 0 and r["torch_legs_per_s"] > 0
        assert r["max_abs_diff"] < 1e-4, r  # both sides computed the same thing
    printed = capsys.readouterr().out
    assert "composite_blend" in printed and "warp legs/s" in printed


@pytest.mark.parametrize(
    "argv, message",
    [
        (["rmp", "--batch", "6"], "multiples of 4"),
        (["rmp", "--cases", "composite,bogus"], "unknown case 'bogus'"),
        (["rmp", "--device", "cuda:7"], "unknown device 'cuda:7': this machine has cpu"),
    ],
)
def test_bench_rmp_rejects_bad_arguments(argv, message, capsys):
    assert bench.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
