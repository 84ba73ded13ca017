"""The learner's curves (warp_quad.eval.learning) from a run directory's metrics.csv and eval/curve JSON."""

import json

import numpy as np

from warp_quad.eval.learning import learning_figure, read_learning_run


def _run(tmp_path, name, noise_column="action_noise", curve=True):
    run = tmp_path / name
    (run / "eval").mkdir(parents=True)
    lines = [f"iteration,samples,mean_episode_length,success_fraction,{noise_column}"]
    lines += [f"{i},{i * 1000},{10.0 * i},{'nan' if i < 3 else i / 10},{1.0 - i / 20}" for i in range(1, 8)]
    (run / "metrics.csv").write_text("\n".join(lines) + "\n")
    if curve:
        points = [{"samples": 3000, "success": 0.1}, {"samples": 7000, "success": 0.6}]
        (run / "eval" / "curve_seed0.json").write_text(json.dumps({"curve": points}))
    return run


def test_reads_noise_success_and_the_deterministic_evaluations(tmp_path):
    run = read_learning_run(_run(tmp_path, "walk4_ours_seed0"), "walk4", "ours", 0)
    assert run.noise_column == "action_noise"
    np.testing.assert_allclose(run.noise, [1.0 - i / 20 for i in range(1, 8)])
    assert np.isnan(run.success[0]) and run.success[-1] == 0.7
    assert run.evaluated == [(3000.0, 0.1), (7000.0, 0.6)]


def test_older_runs_fall_back_to_the_std_and_runs_without_either_are_left_out(tmp_path):
    old = read_learning_run(_run(tmp_path, "a", noise_column="action_std", curve=False), "walk3", "old", 1)
    assert old.noise_column == "action_std" and old.evaluated == []
    assert read_learning_run(_run(tmp_path, "b", noise_column="kl"), "walk3", "x", 0) is None


def test_figure_has_a_column_per_task_and_a_line_per_run(tmp_path):
    runs = [read_learning_run(_run(tmp_path, f"r{i}"), task, f"m{i}", 0) for i, task in enumerate(["walk3", "walk4"])]
    figure = learning_figure(runs)
    axes = figure.get_axes()
    assert len(axes) == 6 and axes[0].get_title() == "walk4" and axes[1].get_title() == "walk3"
    assert len(axes[0].get_lines()) == 1 and len(axes[2].get_lines()) == 2  # success: training line + eval markers


def test_curves_table_has_the_first_checkpoint_at_the_level_and_the_drop_from_the_best(tmp_path):
    from warp_quad.eval.learning import curves_markdown

    run = tmp_path / "walk1_ours_seed1"
    (run / "eval").mkdir(parents=True)
    (run / "metrics.csv").write_text("iteration,samples,mean_episode_length,success_fraction,action_noise\n1,1,1,1,1\n")
    points = [(1e6, 0.5, 0.0), (2e6, 0.96, 0.9), (3e6, 1.0, 0.97), (4e6, 1.0, 1.0), (5e6, 0.93, 0.91)]
    curve = [{"samples": n, "success": s, "tracking_success": t} for n, s, t in points]
    (run / "eval" / "curve_seed0.json").write_text(json.dumps({"curve": curve}))
    table = curves_markdown(
        [read_learning_run(run, "walk1", "ours", 1), read_learning_run(_run(tmp_path, "x"), "walk4", "m", 0)]
    )
    rows = [line for line in table.splitlines() if line.startswith("| walk")]
    assert rows[0].startswith(
        "| walk4 | m | 0 | 2 from 0.0M | not reached | — |"
    )  # older curves without tracking: a dash
    assert rows[1] == "| walk1 | ours | 1 | 5 from 1.0M | 2.0M | 3.0M | 100.0% (3.0M) | 93.0% (5.0M) | 7.0 |"
