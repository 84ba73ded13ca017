import json
import os
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest
import yaml

from warp_quad.eval.metrics import summarize_episodes
from warp_quad.eval.record import SCHEMA, build_record, read_record, validate_record
from warp_quad.eval.report import TrainingRun, find_evaluations, seed_band, table1_markdown
from warp_quad.report import main, write_report


def _record(
    task="walk2",
    method="ours",
    seed=0,
    offset=(0.01, 0.02, 0.03),
    falls=0,
    episodes=10,
    train_seed=0,
    contact_steps=None,
):
    """contact_steps: steps (of the 5) on which every episode's LF leg is down, all other legs always down."""
    horizon = 5
    com_error = np.broadcast_to(np.asarray(offset), (horizon, episodes, 3)).copy()
    terminated = np.zeros((horizon, episodes), bool)
    truncated = np.zeros((horizon, episodes), bool)
    terminated[1, :falls] = True
    truncated[-1] = True
    choice = np.zeros((horizon, episodes, 4), np.int64)
    choice[:, :, 0] = 1
    contact = None
    if contact_steps is not None:
        contact = np.ones((horizon, episodes, 4), bool)
        contact[contact_steps:, :, 0] = False
    penalised = {"walk2": ("LF", "RF"), "walk1": ("LF", "RF", "RH")}.get(task, ())
    summary = summarize_episodes(
        com_error,
        terminated,
        truncated,
        choice if method == "ours" else None,
        leg_contact=contact,
        penalised_legs=penalised,
    )
    return build_record(
        summary,
        task=task,
        method=method,
        checkpoint=f"runs/{method}/model.pt",
        seed=seed,
        device="cpu",
        randomization=True,
        control_dt=0.02,
        max_episode_length=horizon,
        revision="abc123",
        extra={"train_seed": train_seed},
    )


def _write(path, obj):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj))
    return path


def test_record_holds_the_summary_and_validates(tmp_path):
    record = _record(falls=3)
    assert record["schema"] == SCHEMA
    assert record["success"]["count"] == 7 and record["falls"] == 3
    assert record["com_abs_dev"]["mean"] == pytest.approx([0.01, 0.02, 0.03])
    assert record["rmp_choice"]["per_leg"]["LF"] == [0.0, 1.0]
    assert record["rmp_choice"]["overall"] == pytest.approx([0.75, 0.25])
    assert record["episode_length"]["mean_s"] == pytest.approx((3 * 2 + 7 * 5) / 10 * 0.02)
    broken = dict(record, success=dict(record["success"], rate=0.9))
    with pytest.raises(ValueError, match="success.rate"):
        validate_record(broken, "x.json")
    with pytest.raises(ValueError, match="missing field 'seed'"):
        validate_record({k: v for k, v in record.items() if k != "seed"}, "x.json")


def test_table1_pools_seeds_marks_missing_cells_and_shows_paper_numbers(tmp_path):
    _write(tmp_path / "a" / "eval_s0.json", _record(seed=0, offset=(0.01, 0.02, 0.03), falls=1))
    # a second trained run (training seed 1) evaluated with the same evaluation seed: pooled, not a duplicate
    _write(tmp_path / "a" / "eval_s1.json", _record(seed=0, train_seed=1, offset=(0.03, 0.04, 0.05), falls=0))
    _write(tmp_path / "b" / "ppo.json", _record(method="ppo", offset=(0.1, 0.1, 0.1), falls=10))
    _write(tmp_path / "b" / "unrelated.json", {"hello": 1})  # other JSON files are skipped
    evaluations = find_evaluations([tmp_path])
    assert len(evaluations) == 3
    text = table1_markdown(evaluations)
    walk2 = next(line for line in text.splitlines() if line.startswith("| walk2 |"))
    cells = [c.strip() for c in walk2.strip("|").split("|")]
    # task, then per method (ours, ppo, mappo, mpc): ours, paper, tracking success, penalised contact
    assert cells[1].startswith("2.00/3.00/4.00, 95.0% [") and "n=20, 2 runs" in cells[1]
    assert cells[2] == "1.15/1.13/0.62, 98.3%"
    assert cells[3].startswith("95.0% [")  # planar deviations of 2.2 and 5 cm: every success also tracks
    assert cells[4] == "—"  # these records hold no contact fractions (as schema /1 records)
    assert cells[5].startswith("10.00/10.00/10.00, 0.0% [0.0, ")
    assert cells[9] == "—" and cells[13] == "—"
    walk1 = next(line for line in text.splitlines() if line.startswith("| walk1 |"))
    walk1_cells = [c.strip() for c in walk1.strip("|").split("|")]
    assert walk1_cells[6] == "17.4/14.2/6.7, failed" and walk1_cells[1::4] == ["—"] * 4
    assert text.count("| walk2 | ours |") == 2  # detail rows, one per evaluation
    for table in text.split("\n\n"):  # every row of every markdown table has the header's column count
        rows = [line for line in table.splitlines() if line.startswith("|")]
        assert len({row.count("|") for row in rows}) <= 1, table


def test_table1_says_where_ours_differs_from_each_method_with_newcombes_interval(tmp_path):
    from warp_quad.eval.metrics import difference_interval

    def section(text):
        return text.split("## Ours against the other methods")[1].split("## Evaluations")[0]

    ours = _write(tmp_path / "ours.json", _record(episodes=20, falls=0))
    alone = table1_markdown(find_evaluations([ours]))
    assert "## Ours against the other methods" in alone and "| walk2 | on | 98.3%, inside our interval |" in alone
    assert "| walk2 | ppo |" not in alone  # nothing to compare with
    _write(tmp_path / "ppo.json", _record(method="ppo", episodes=20, falls=10))
    _write(tmp_path / "mappo.json", _record(method="mappo", episodes=20, falls=1))
    text = section(table1_markdown(find_evaluations([tmp_path])))
    low, high = difference_interval(20, 20, 10, 20)
    ppo = next(line for line in text.splitlines() if line.startswith("| walk2 | ppo |"))
    assert f"+50.0 points [{100 * low:+.1f}, {100 * high:+.1f}]: ours higher" in ppo
    mappo = next(line for line in text.splitlines() if line.startswith("| walk2 | mappo |"))
    assert "+5.0 points [" in mappo and "no difference shown" in mappo  # 20 / 20 against 19 / 20
    _write(tmp_path / "walk1.json", _record(task="walk1", episodes=300, falls=2))
    assert "| walk1 | on | 86.2%, below our interval |" in table1_markdown(find_evaluations([tmp_path]))


def test_penalised_contact_fraction_reaches_the_record_table_and_detail_row(tmp_path):
    # LF down on the first 2 of 5 steps; falls end episodes at step 2, so fallen episodes count 2 of 2 steps
    record = _record(task="walk2", falls=4, contact_steps=2)
    contact = record["leg_contact"]
    assert contact["penalised_legs"] == ["LF", "RF"] and contact["per_leg"]["RF"] == 1.0
    assert contact["per_leg"]["LF"] == pytest.approx((4 * 2 + 6 * 2) / (4 * 2 + 6 * 5))
    assert contact["penalised_any"] == 1.0  # RF is always down
    lifted = _record(task="walk4", contact_steps=0)
    assert lifted["leg_contact"]["penalised_legs"] == [] and lifted["leg_contact"]["penalised_any"] is None
    one_leg = _record(task="walk1", method="ppo", contact_steps=5)
    _write(tmp_path / "walk2.json", record)
    _write(tmp_path / "walk1.json", one_leg)
    text = table1_markdown(find_evaluations([tmp_path]))
    walk2 = [c.strip() for c in next(l for l in text.splitlines() if l.startswith("| walk2 |")).strip("|").split("|")]
    assert walk2[4] == "100.0%"
    assert "| 100.0% (LF 52.6%, RF 100.0%) |" in text  # detail row of the walk2 evaluation
    # a schema /1 record (no contact field) still reads, with no contact fractions
    old = {k: v for k, v in record.items() if k != "leg_contact"} | {"schema": "warp_quad.evaluation/1"}
    assert read_record(_write(tmp_path / "old" / "v1.json", old))["leg_contact"] is None
    with pytest.raises(ValueError, match="penalised_any"):
        validate_record(dict(record, leg_contact=dict(contact, penalised_any=1.5)), "x.json")


def test_thigh_contact_reaches_the_record_and_detail_row_and_older_records_have_none(tmp_path):
    horizon, episodes = 5, 4
    terminated = np.zeros((horizon, episodes), bool)
    truncated = np.zeros((horizon, episodes), bool)
    truncated[-1] = True
    thigh = np.zeros((horizon, episodes, 4), bool)
    thigh[:, 0, 2] = True  # episode 0 lies on its LH leg all along
    thigh[:2, 1, 3] = True  # episode 1 has its RH knee down for 2 steps
    summary = summarize_episodes(np.zeros((horizon, episodes, 3)), terminated, truncated, thigh_contact=thigh)
    record = build_record(
        summary, task="walk1", method="ppo", checkpoint=None, seed=0, device="cpu", randomization=True,
        control_dt=0.02, max_episode_length=horizon, revision="abc123",
    )  # fmt: skip
    assert record["thigh_contact"]["per_leg"] == {"LF": 0.0, "RF": 0.0, "LH": 0.25, "RH": 0.1}
    assert record["thigh_contact"]["any"] == pytest.approx(7 / 20)
    path = _write(tmp_path / "walk1.json", record)
    assert "| 35.0% |" in table1_markdown(find_evaluations([tmp_path]))
    older = _record(task="walk1", method="ppo")
    assert "thigh_contact" not in older and read_record(_write(tmp_path / "o" / "a.json", older))
    with pytest.raises(ValueError, match="thigh_contact"):
        validate_record(dict(record, thigh_contact={"per_leg": {"LF": 2.0}, "any": 0.1}), str(path))


def test_duplicate_seed_and_corrupt_json_are_refused_with_the_paths(tmp_path):
    _write(tmp_path / "x.json", _record(seed=3))
    _write(tmp_path / "y.json", _record(seed=3))
    with pytest.raises(ValueError, match=r"evaluation seed=3.*x\.json.*y\.json"):
        table1_markdown(find_evaluations([tmp_path]))
    bad = tmp_path / "z" / "broken.json"
    bad.parent.mkdir()
    bad.write_text('{"schema": "warp_quad.evaluation/1", "task": ')
    with pytest.raises(ValueError, match="broken.json: not a readable JSON"):
        read_record(bad)


def _run(samples, lengths, seed=0):
    return TrainingRun(None, "walk2", "ours", seed, np.asarray(samples, float), np.asarray(lengths, float))


def test_seed_band_averages_only_seeds_that_reached_each_sample_count():
    slow = _run([0, 100, 200], [0, 100, 200], seed=0)  # length = samples
    fast = _run([0, 100], [0, 300], seed=1)  # length = 3 * samples, shorter run
    grid, mean, std, counted, lowest, highest = seed_band([slow, fast], points=3)
    assert grid.tolist() == [0, 100, 200]
    assert mean.tolist() == [0, 200, 200] and counted.tolist() == [2, 2, 1]
    assert std[1] == pytest.approx(np.std([100, 300], ddof=1)) and std[2] == 0
    assert lowest.tolist() == [0, 100, 200] and highest.tolist() == [0, 300, 200]  # the band's limits


def _training_dir(root, task, method, seed, scale):
    root.mkdir(parents=True)
    (root / "config.yaml").write_text(
        yaml.safe_dump({"task": {"name": task}, "method": method, "learner": {"seed": seed}})
    )
    rows = ["iteration,samples,mean_episode_length,mean_reward"]
    rows.append("0,0,,0.0")  # no episode ended yet: skipped
    rows += [f"{i},{i * 1000},{scale * i},1.0" for i in range(1, 6)]
    (root / "metrics.csv").write_text("\n".join(rows) + "\n")


def test_report_cli_writes_table_and_figure_png_svg(tmp_path, capsys):
    runs = tmp_path / "runs"
    for seed in (0, 1):
        _training_dir(runs / f"walk2_ours_s{seed}", "walk2", "ours", seed, scale=10 + seed)
    _training_dir(runs / "walk2_ppo_s0", "walk2", "ppo", 0, scale=2)
    _training_dir(runs / "walk4_ppo_s0", "walk4", "ppo", 0, scale=5)
    _write(runs / "eval.json", _record())
    out = tmp_path / "report"
    assert main(["--runs", str(runs), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["figure4.png", "figure4.svg", "table1.md"]
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"written 3 file(s) to {out}"
    assert (out / "figure4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    svg = ElementTree.parse(out / "figure4.svg").getroot()
    assert svg.tag.endswith("svg")
    svg_text = (out / "figure4.svg").read_text()
    for label in ("walk4", "walk2", "ours (2 seeds)", "ppo (1 seed)", "environment samples [k]"):
        assert label in svg_text  # matplotlib writes text as <!-- label --> comments in SVG
    assert "| walk2 | 1.00/2.00/3.00, 100.0%" in (out / "table1.md").read_text()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files left
    mask = os.umask(0)
    os.umask(mask)
    assert (out / "table1.md").stat().st_mode & 0o777 == 0o666 & ~mask  # not mkstemp's 0600


def test_report_refuses_empty_and_missing_inputs(tmp_path, capsys):
    assert main(["--runs", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "no evaluation JSON and no training run" in capsys.readouterr().err
    early = tmp_path / "early"
    _training_dir(early, "walk4", "ours", 0, scale=1)
    (early / "metrics.csv").write_text("samples,mean_episode_length\n100,nan\n200,\n")
    assert main(["--runs", str(early), "--out", str(tmp_path / "o")]) == 2
    assert "skipped training run" in capsys.readouterr().err
    assert main(["--runs", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    with pytest.raises(FileNotFoundError, match="nope"):
        write_report([tmp_path / "nope"], tmp_path / "o")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.yaml").write_text("method: ours\nseed: 0\n")
    (bad / "metrics.csv").write_text("samples,mean_episode_length\n1,2\n")
    with pytest.raises(ValueError, match="no 'task'"):
        write_report([bad], tmp_path / "o")


def _timed_training_dir(root, task, method, seed, success_rate):
    """A run whose CSV has wall_time and success_fraction columns (as the trainer writes them)."""
    _training_dir(root, task, method, seed, scale=10)
    rows = ["iteration,samples,wall_time,mean_episode_length,success_fraction"]
    rows += [f"{i},{i * 1000},{2.0 * i},{10 * i},{min(1.0, success_rate * i)}" for i in range(1, 6)]
    (root / "metrics.csv").write_text("\n".join(rows) + "\n")


def test_group_by_run_names_rows_and_curves_after_run_directories(tmp_path):
    runs = tmp_path / "runs"
    for name in ("walk2_ours_seed0", "walk2_ours_seed1", "walk2_ours_choice-random_seed0"):
        _timed_training_dir(runs / name, "walk2", "ours", int(name[-1]), success_rate=0.2)
        _write(runs / name / "eval" / "final_seed0.json", _record(train_seed=int(name[-1])))
    with pytest.raises(ValueError, match="two evaluations"):  # by method, seed 0 of both variants collide
        write_report([runs], tmp_path / "by_method")
    written = write_report([runs], tmp_path / "study", group_by="run")
    assert sorted(p.name for p in written) == [
        "figure4.png",
        "figure4.svg",
        "figure4_wall.png",
        "figure4_wall.svg",
        "table1.md",
    ]
    table = (tmp_path / "study" / "table1.md").read_text()
    header = next(line for line in table.splitlines() if line.startswith("| task |"))
    assert "| ours | ours (paper) |" in header and "| ours_choice-random |" in header
    walk2 = [c.strip() for c in next(l for l in table.splitlines() if l.startswith("| walk2 |")).strip("|").split("|")]
    assert "n=20, 2 runs" in walk2[1]  # the two seeds of plain ours pool; the variant is a cell of its own
    wall_svg = (tmp_path / "study" / "figure4_wall.svg").read_text()
    for label in (
        "training wall-clock time [s]",
        "training-time success fraction",
        "ours (2 seeds)",
        "ours_choice-random (1 seed)",
    ):
        assert label in wall_svg


def test_run_label_strips_task_and_seed():
    from pathlib import Path

    from warp_quad.eval.report import run_label

    assert run_label(Path("walk2_ours_choice-random_seed0"), "walk2") == "ours_choice-random"
    assert run_label(Path("walk4_ppo_seed12"), "walk4") == "ppo"
    assert run_label(Path("my_run"), "walk4") == "my_run"


def test_tracking_success_needs_the_com_near_its_target_not_only_no_fall(tmp_path):
    near = _record(offset=(0.03, 0.04, 0.0), falls=0)  # planar deviation 5 cm: tracks
    far = _record(offset=(0.3, 0.4, 0.0), falls=0)  # 50 cm: survives without walking after the target
    assert near["tracking_success"]["count"] == near["success"]["count"] > 0
    assert far["success"]["count"] == near["success"]["count"] and far["tracking_success"]["count"] == 0
    assert far["tracking_success"]["planar_com_dev_mean_m"] == pytest.approx(0.5)
    assert far["tracking_success"]["tolerance_m"] == 0.10
    older = {k: v for k, v in far.items() if k != "tracking_success"}  # records written before the field
    _write(tmp_path / "old.json", older)
    text = table1_markdown(find_evaluations([tmp_path]))
    walk2 = next(line for line in text.splitlines() if line.startswith("| walk2 |"))
    assert [c.strip() for c in walk2.strip("|").split("|")][3] == "—"
