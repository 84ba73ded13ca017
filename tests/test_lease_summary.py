"""tools/lease_summary.py: a lease README's numbers come from the lease's files, as the README states them."""

import csv
import json
import shutil
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LEASE = REPO / "results" / "gpu_h200_2026-12-25f"  # a committed lease with runs, planner probes, CPU checks, benches


def row(text: str, first_cell: str) -> list[str]:
    line = next(line for line in text.splitlines() if line.startswith(f"| {first_cell} |"))
    return [cell.strip() for cell in line.strip("|").split("|")]


def test_a_committed_lease_reads_as_its_readme_states_it(load_tool):
    text = load_tool("lease_summary").summary(LEASE)
    floor = row(text, "`std/walk1_ours-minstd0.1_seed0`")
    assert floor[1:4] == ["100.1M", "99.7 % [98.1, 99.9]", "99.7 %"]
    assert floor[5] == "21.3 % (LF 11.9, RF 7.1, RH 7.5)"
    assert floor[8:] == ["0.93 / 12.4M", "0.107 / 0.169", "486,787 / 487,190", "0"]
    probe = row(text, "`mpc/walk3_support1-fall300`")
    assert probe[1:5] == ["walk3 / mpc", "16", "75.0 % [50.5, 89.8]", "0.0 %"] and probe[-1] == "3,200 / 0.229"
    check = row(text, "`walk1_ours_contact20-kneel-fall4000_seed0_eval_seed1.json`")
    assert check[1:4] == ["64", "1", "92.2 % [83.0, 96.6]"]
    bench = row(text, "4,096")
    assert bench[2:4] == ["defaults", "287,764"] and bench[9] == "24.6 %"  # (0.69 + 0.28 + 2.53) of 14.23 ms
    assert "| 4,096 | 579,356 | 554,172 (1.05x) | 487,521 (1.19x) | 551,113 (1.05x) | 143 / 143 / 143 / 143 |" in text
    for line in text.splitlines():  # every table's separator row has one cell per header cell
        if line.startswith("|---"):
            header = text.splitlines()[text.splitlines().index(line) - 1]
            assert line.count("|") == header.count("|"), header


def test_training_columns_read_the_first_iteration_at_095_and_sum_the_faults(tmp_path, load_tool):
    tool = load_tool("lease_summary")
    source = LEASE / "walk1" / "walk1_ours_contact10-kneel-fall2000_seed0"
    run = tmp_path / "walk1" / "run_seed0"
    (run / "eval").mkdir(parents=True)
    shutil.copy(source / "eval" / "final_seed0.json", run / "eval" / "final_seed0.json")
    rows = list(csv.DictReader((source / "metrics.csv").open()))[:3]
    for i, r in enumerate(rows):
        r["success_fraction"] = ("0.5", "0.96", "0.2")[i]
        r["diverged_resets"], r["contact_overflows"] = ("0", "2", "0")[i], ("1", "0", "0")[i]
    with (run / "metrics.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    cells = row(tool.summary(tmp_path), "`walk1/run_seed0`")
    assert cells[8] == f"0.20 / {float(rows[1]['samples']) / 1e6:.1f}M"  # the last iteration, the first at 0.95
    assert cells[-1] == "3"  # 2 diverged worlds + 1 contact overflow
    record = json.loads((run / "eval" / "final_seed0.json").read_text())
    assert cells[2].startswith(f"{100 * record['success']['rate']:.1f} %")


def test_a_folder_without_a_lease_is_a_clear_error(tmp_path, load_tool, capsys):
    tool = load_tool("lease_summary")
    assert tool.main([str(tmp_path / "missing")]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert tool.main([str(tmp_path)]) == 2
    assert "has no runs" in capsys.readouterr().err


def test_a_learner_sweep_gets_its_own_rows_and_only_evaluations_count_as_cpu_checks(load_tool):
    text = load_tool("lease_summary").summary(REPO / "results" / "gpu_h200_2026-12-25g")
    rows = [line for line in text.splitlines() if line.startswith("| 4,096 | ours |")]
    assert [r.split("|")[3].strip() for r in rows] == ["defaults", "`learner.graph_act=true`"]
    assert "| 294,503 | 0.42 |" in rows[1]
    check = row(text, "`solver_walk1_trained4-6/walk1_ours_solver10-10_seed1.json`")
    assert check[1:4] == ["64", "1", "95.3 % [87.1, 98.4]"]
    assert "solver_study.json" not in text and "sim2sim" not in text  # not evaluation records
