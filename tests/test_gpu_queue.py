"""tools/gpu_queue.py (the queue behind tools/gpu_session.sh): plan order, states from files, resume, packing."""

import importlib.util
import io
import os
import sys
import tarfile
from pathlib import Path

import pytest

from warp_quad.utils.provenance import git_revision

TOOL = Path(__file__).resolve().parent.parent / "tools" / "gpu_queue.py"


@pytest.fixture
def queue(tmp_path, monkeypatch):
    monkeypatch.setenv("RUNS", str(tmp_path / "runs"))
    monkeypatch.setenv("SAMPLES", "5e6")
    monkeypatch.delenv("DRY_RUN", raising=False)
    monkeypatch.delenv("PLAN_FILTER", raising=False)
    monkeypatch.setenv("MPC_TASKS", "walk4 walk2")
    monkeypatch.delenv("RUN_OVERRIDES", raising=False)
    return load_queue(monkeypatch)


def load_queue(monkeypatch):
    """The tool as a module, its settings read from the environment as it is now."""
    spec = importlib.util.spec_from_file_location("gpu_queue", TOOL)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "gpu_queue", module)  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_plan_is_the_campaign_order_with_the_samples_set_for_every_run(queue):
    queue.write_plan()
    entries = queue.read_queue()
    names = [e.name for e in entries]
    ours = [
        *("walk4_ours_seed0", "walk4_ours-gaussian_seed0", "walk4_ours-ent0.01_seed0"),
        *("walk3_ours_seed0", "walk3_ours-ent0.01_seed0", "walk2_ours_seed0", "walk2_ours-ent0_seed0"),
        "walk1_ours_seed0",
    ]
    assert names[:8] == ours  # ours on the four tasks, each followed by its learner comparison
    assert {e.group for e in entries[:8] if "-" in e.name} == {"std"}
    previous_bonus = ["learner.entropy_coef_continuous=0.01"]  # the learners before today's spell out what changed
    assert entries[2].train_overrides == previous_bonus == entries[4].train_overrides
    # walk2's own learner setting goes onto every walk2 run of every method, and its study takes it off
    walk2 = [e for e in entries if e.task == "walk2" and e.trains]
    assert {e.method for e in walk2} == {"ours", "mappo", "ppo"} and len(walk2) > 4
    assert all(e.train_overrides == previous_bonus for e in walk2 if e.name in ("walk2_ours_seed0", "walk2_ppo_seed0"))
    assert entries[6].train_overrides == ["learner.entropy_coef_continuous=0.0"]
    assert all("learner.entropy_coef_continuous=0.01" not in e.train_overrides for e in entries if e.task == "walk1")
    from warp_quad.learn.config import TASK_LEARNER_DEFAULTS  # what `train --task` applies: the same settings

    spelled = {
        task: {f"learner.{key}={value}" for key, value in own.items()} for task, own in TASK_LEARNER_DEFAULTS.items()
    }
    assert spelled == {task: set(items) for task, items in queue.TASK_LEARNER.items()}
    assert entries[1].train_overrides == ["learner.distribution=gaussian", "learner.std_mode=bounded", *previous_bonus]
    assert (entries[8].name, entries[8].group) == ("walk4_ours_solver4-6_seed0", "solver")
    assert entries[8].train_overrides == ["env.sim.solver_iterations=4", "env.sim.ls_iterations=6"]
    baselines = [f"{t}_{m}_seed0" for t in ("walk4", "walk3", "walk2", "walk1") for m in ("mappo", "ppo")]
    assert names[9:17] == baselines and {e.group for e in entries[9:17]} == {"table1"}
    assert names[17:19] == ["fail1-lift_ours_seed0", "fail1-limp_ours_seed0"]
    under = ["walk4_ours_seed0_under-lift", "walk4_ours_seed0_under-limp"]
    under += ["walk3_ours_seed0_under-lift-LF", "walk3_ours_seed0_under-limp-LF"]
    assert names[19:23] == under and not any(e.trains for e in entries[19:23])  # seconds each: before the baselines
    assert entries[22].overrides == ["source=walk3_ours_seed0", "failure=limp", "failure-legs=LF"]
    failure = [f"{t}_{m}_seed0" for m in ("mappo", "ppo") for t in ("fail1-lift", "fail1-limp")]
    assert names[23:27] == failure and {e.group for e in entries[17:27]} == {"failure"}
    assert names[27:32] == [*(f"{t}_ours_seed1" for t in ("walk4", "walk3", "walk2", "walk1")), "walk4_ours_seed2"]
    assert entries[31].seed == 2 and entries[31].train_overrides == entries[0].train_overrides
    assert (names[32], entries[32].seed, entries[32].group) == ("walk4_ppo_seed1", 1, "table1")
    assert entries[32].train_overrides == entries[10].train_overrides  # walk4_ppo_seed0's settings
    studies = {e.name: e.train_overrides for e in entries[33:-2]}
    assert studies["walk2_ours_choice-random_seed0"] == [*previous_bonus, "env.action.choice=random"]
    assert studies["walk1_ours_choice-collision_seed0"] == ["env.action.choice=collision"]
    assert studies["walk3_ours-gaussian_seed0"] == entries[1].train_overrides
    assert studies["walk1_ours_endcontact_seed0"] == ["env.task.end_on_penalised_contact=true"]
    grace = ["env.task.end_on_penalised_contact=true", "env.task.penalised_contact_grace_s=2.0"]
    assert studies["walk1_ours_endcontact-grace2_seed0"] == grace
    kneel = ["env.task.reward_weights.contact_penalty=-5.0", "env.task.end_on_thigh_contact=true"]
    assert studies["walk1_ours_contact5-kneel_seed0"] == kneel
    for charge in (500, 1000):  # and a fall costing the robot something, so that dying is no way out of the penalty
        fall = [*kneel, f"env.task.reward_weights.fall=-{charge}.0"]
        assert studies[f"walk1_ours_contact5-kneel-fall{charge}_seed0"] == fall
    assert studies["walk1_ours_endcontact-grace2-fall500_seed0"] == [*grace, "env.task.reward_weights.fall=-500.0"]
    floor = ["learner.std_mode=bounded", "learner.min_std=0.1"]  # the std floor, on every task before a default
    floored = [e for e in entries if e.name.split("_")[1].endswith("-minstd0.1")]
    assert [(e.task, e.method, e.seed) for e in floored] == [
        ("walk1", "ours", 0),
        ("walk2", "ours", 0),
        ("walk1", "ours", 1),
        ("walk1", "mappo", 0),
        ("walk3", "ours", 0),
        ("walk4", "ours", 0),
    ]
    assert all(e.train_overrides[-2:] == floor and e.group == "std" for e in floored)
    assert studies["walk2_ours-minstd0.1_seed0"] == [*previous_bonus, *floor]  # walk2 keeps its entropy bonus
    longer = entries[names.index("walk1_ours_contact20-kneel-fall4000-x2_seed0")]  # the same settings, longer
    assert longer.train_overrides == studies["walk1_ours_contact20-kneel-fall4000_seed0"]
    solver = [e for e in entries if e.group == "solver"]  # walk4's first, then the tasks with the most contact changes
    assert [e.task for e in solver] == ["walk4", "walk1", "walk2", "walk1", "walk3"]
    assert all(entries[8].train_overrides[0] in e.train_overrides for e in solver)
    assert solver[3].train_overrides[-2:] == floor  # walk1's second with the std floor too
    assert solver[4].train_overrides[-2:] == entries[8].train_overrides  # walk3 at 4 / 6 alone
    assert studies["walk2_ours_solver4-6_seed0"] == [*previous_bonus, *entries[8].train_overrides]
    after = names.index("walk1_ours-minstd0.1_seed0")  # the 4 / 6 runs first after the floor's first run: the fastest
    first = ["walk1_ours_solver4-6_seed0", "walk2_ours_solver4-6_seed0", "walk2_ours-entdecay50M_seed0"]
    assert names[after + 1 : after + 6] == [
        *first,
        "walk1_ours_solver4-6-minstd0.1_seed0",
        "walk3_ours_solver4-6_seed0",
    ]
    decaying = entries[names.index("walk2_ours-entdecay50M_seed0")]
    assert decaying.group == "std" and decaying.train_overrides[-1] == "learner.entropy_decay_samples=50e6"
    assert studies["walk2_ours-entdecay50M_seed0"].count("learner.entropy_coef_continuous=0.01") == 1
    baseline_seeds = ["walk2_mappo_seed1", "walk1_ppo_seed1", "walk1_mappo_seed1"]
    assert [n for n in names if n in baseline_seeds] == baseline_seeds  # the baselines' second seeds
    assert {e.seed for e in entries if e.name in baseline_seeds} == {1}
    seed0 = {e.name: e.train_overrides for e in entries if e.name in ("walk2_mappo_seed0", "walk1_mappo_seed0")}
    assert entries[names.index("walk2_mappo_seed1")].train_overrides == seed0["walk2_mappo_seed0"]
    walk1_mappo_seed1 = entries[names.index("walk1_mappo_seed1")]
    assert walk1_mappo_seed1.train_overrides == seed0["walk1_mappo_seed0"]  # the budget the mistaken 11M run lacked
    # the MPC cells last: a planner beside the queue halves its speed
    assert names[-2:] == ["walk4_mpc", "walk2_mpc"] and not any(e.trains for e in entries[-2:])
    assert all(e.samples == 5_000_000 for e in entries if e.trains)  # SAMPLES, when set, is every run's budget
    queue.write_plan()  # a second call keeps the (possibly edited) queue
    assert [e.name for e in queue.read_queue()] == names


def test_without_samples_each_task_gets_its_campaign_budget(queue, monkeypatch):
    monkeypatch.delenv("SAMPLES")
    monkeypatch.setenv("BUDGET_WALK21", "120e6")
    budgets = {e.name: e.samples for e in queue.default_plan() if e.trains}
    assert budgets["walk4_ours_seed0"] == budgets["fail1-limp_ppo_seed0"] == 50_000_000
    assert budgets["walk2_mappo_seed0"] == budgets["walk1_ours_seed1"] == 120_000_000
    assert budgets["walk1_ours_contact20-kneel-fall4000-x2_seed0"] == 240_000_000  # twice walk1's, for a slow curve
    walk1 = next(e for e in queue.default_plan() if e.name == "walk1_ours_seed0")
    command = queue.train_command(walk1)
    assert command[command.index("--max-samples") + 1] == "120000000"
    assert not any(item.startswith("run.max_samples") for item in command)  # the budget goes to --max-samples only
    # a line added to queue.tsv by hand without its budget trains to its task's (2026-12-25d: it trained to 11M)
    by_hand = queue.Entry("walk1_mappo_seed1", "table1", "walk1", "mappo", 1, [])
    assert by_hand.samples == 120_000_000
    command = queue.train_command(by_hand)
    assert command[command.index("--max-samples") + 1] == "120000000"


def test_run_overrides_go_onto_every_new_run_and_only_settings_that_do_not_learn(queue, monkeypatch, capsys):
    monkeypatch.setenv("RUN_OVERRIDES", "learner.graph_update=true")
    queue = load_queue(monkeypatch)
    assert queue.main(["plan"]) == 0
    trained = [e for e in queue.read_queue() if e.trains]
    assert trained and all("learner.graph_update=true" in e.train_overrides for e in trained)
    command = queue.train_command(trained[0])
    assert command[command.index("learner.graph_update=true") - 1] != "--resume"
    queue.queue_path().unlink()
    monkeypatch.setenv("RUN_OVERRIDES", "learner.graph_update=true learner.gamma=0.9")  # would make every run a study
    queue = load_queue(monkeypatch)
    assert queue.main(["plan"]) == 2
    assert "'learner.gamma=0.9'" in capsys.readouterr().err and not queue.queue_path().exists()


def test_state_and_commands_come_from_the_files_a_run_leaves(queue):
    queue.write_plan()
    entry = queue.read_queue()[0]
    assert entry.state() == "pending"
    command = queue.train_command(entry)
    assert command[command.index("--max-samples") + 1] == "5000000" and "--resume" not in command
    (entry.run_dir / "checkpoints").mkdir(parents=True)
    (entry.run_dir / "checkpoints" / "latest.pt").write_bytes(b"")
    assert queue.train_command(entry)[2:5] == [
        "warp_quad.train",
        "--resume",
        str(entry.run_dir / "checkpoints" / "latest.pt"),
    ]
    (entry.run_dir / "trained.ok").write_text("")
    assert entry.state() == "trained"
    (entry.run_dir / "eval.running").write_text("")
    assert entry.state() == "evaluating"
    entry.eval_json.parent.mkdir()
    entry.eval_json.write_text("{}")
    assert entry.state() == "done"
    assert queue.eval_command(entry)[-2:] == ["--out", str(entry.eval_json)]
    mpc = next(e for e in queue.read_queue() if e.method == "mpc")
    assert queue.eval_command(mpc)[3:9] == ["--policy", "mpc", "--task", "walk4", "--mpc", "swing_lift=0.3"]


def test_progress_without_seconds_prints_one_status_table(queue, capsys):
    queue.write_plan()
    assert queue.progress(0) == 0
    out = capsys.readouterr().out
    assert out.count("| run | state |") == 1 and "| pending |" in out


def test_a_policy_under_failure_is_evaluated_from_the_checkpoint_its_source_entry_has(queue, tmp_path):
    queue.write_plan()
    entries = {e.name: e for e in queue.read_queue()}
    under = entries["walk3_ours_seed0_under-lift-LF"]
    assert under.state() == "pending" and under.group == "failure"
    trained = entries["walk3_ours_seed0"].run_dir / "checkpoints" / "latest.pt"
    trained.parent.mkdir(parents=True)
    trained.write_bytes(b"")  # trained in this lease
    command = queue.eval_command(under)
    assert command[3:9] == ["--checkpoint", str(trained), "--failure", "lift", "--failure-legs", "LF"]
    assert command[-2:] == ["--out", str(under.eval_json)]
    trained.unlink()  # done in a committed lease instead: its exported policy
    committed = tmp_path / "results" / "gpu_h100_2026-12-23" / "table1" / "walk3_ours_seed0"
    (trained.parent.parent / queue.RESTORED_DONE).write_text(f"{committed}\n")
    assert queue.eval_command(under)[4] == str(committed / "policy.pt")
    walk4 = queue.eval_command(entries["walk4_ours_seed0_under-limp"])
    assert walk4[5:7] == ["--failure", "limp"] and "--failure-legs" not in walk4  # a random leg


def test_restore_takes_a_committed_evaluation_of_a_policy_under_failure(queue, tmp_path):
    queue.write_plan()
    lease = tmp_path / "results" / "gpu_h200_2026-12-25"
    committed = lease / "failure" / "walk4_ours_seed0_under-lift" / "eval" / "final_seed0.json"
    committed.parent.mkdir(parents=True)
    committed.write_text('{"task": "walk4"}')
    assert queue.restore([tmp_path / "results" / "gpu_h100_2026-12-21", lease]) == 0
    entries = {e.name: e for e in queue.read_queue()}
    assert entries["walk4_ours_seed0_under-lift"].state() == "done"
    assert entries["walk4_ours_seed0_under-lift"].eval_json.read_text() == '{"task": "walk4"}'
    assert (entries["walk4_ours_seed0_under-lift"].run_dir / queue.RESTORED_DONE).exists()  # collect skips it
    assert entries["walk4_ours_seed0_under-limp"].state() == "pending"  # not evaluated anywhere yet


def test_mpc_settings_reach_the_planner_as_mpc_overrides(queue, monkeypatch):
    monkeypatch.setenv("MPC_SETTINGS", "samples=512 gait_weight=0.1")
    mpc = next(e for e in queue.default_plan() if e.method == "mpc")
    command = queue.eval_command(mpc)
    assert command[3:11] == ["--policy", "mpc", "--task", "walk4", "--mpc", "samples=512", "--mpc", "gait_weight=0.1"]


def mpc_evaluation(lease: Path, name: str, task: str, overrides: list[str], episodes: int, drop=()) -> Path:
    """An MPC evaluation record as `evaluate --policy mpc` writes it on CUDA (`drop`: settings it predates)."""
    import json

    from warp_quad.mpc.config import apply_overrides, for_device, to_record

    planner = to_record(apply_overrides(for_device("cuda:0"), overrides))
    for key in drop:
        del planner[key]
    record = {"task": task, "method": "mpc", "seed": 0, "randomization": True, "episodes": episodes}
    record["extra"] = {"planner": planner, "episode_seconds_override": False}
    path = lease / "mpc" / name / "eval" / "final_seed0.json"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(record))
    return path.parent.parent


def test_every_task_has_an_mpc_cell_with_its_own_planner_settings(queue, monkeypatch):
    monkeypatch.delenv("MPC_TASKS")
    monkeypatch.delenv("MPC_SETTINGS", raising=False)
    queue = load_queue(monkeypatch)
    cells = [e for e in queue.default_plan() if e.method == "mpc"]
    tasks = ("walk4", "walk3", "walk2", "walk1")
    assert [(e.name, e.overrides) for e in cells] == [(f"{t}_mpc", list(queue.MPC_CELLS[t])) for t in tasks]
    command = queue.eval_command(cells[2])
    assert command[3:11] == [
        "--policy",
        "mpc",
        "--task",
        "walk2",
        "--mpc",
        "support_weight=1",
        "--mpc",
        "fall_cost=300",
    ]
    assert command[command.index("--episodes") + 1] == str(queue.MPC_EPISODES) == "64"  # not the learned cells' 300
    monkeypatch.setenv("MPC_EPISODES", "128")
    command = load_queue(monkeypatch).eval_command(cells[2])
    assert command[command.index("--episodes") + 1] == "128"


def test_restore_takes_an_mpc_cell_evaluated_at_its_settings_and_episodes(queue, tmp_path):
    queue.write_plan()
    entries = {e.name: e for e in queue.read_queue()}
    walk4, walk2 = entries["walk4_mpc"], entries["walk2_mpc"]
    older, newer = tmp_path / "results" / "gpu_h100_2026-12-21", tmp_path / "results" / "gpu_h100_2026-12-25"
    # the cell's settings, from before `lean` existed (it counts at its default) and on a planner batch of its own
    cell = mpc_evaluation(older, "walk4_cell", "walk4", [*walk4.overrides, "max_planning_worlds=4096"], 64, ["lean"])
    mpc_evaluation(newer, "walk4_probe", "walk4", walk4.overrides, 16)  # too few episodes for the cell
    mpc_evaluation(newer, "walk4_k512", "walk4", [*walk4.overrides, "samples=512"], 64)  # another planner
    mpc_evaluation(newer, "walk2_as_walk4", "walk4", walk2.overrides, 64)  # walk2's settings on another task
    assert [run.name for _, run in queue.planner_evaluations(walk4, [older, newer])] == ["walk4_cell", "walk4_probe"]
    assert queue.restore([older, newer]) == 0
    assert walk4.state() == "done" and (walk4.run_dir / queue.RESTORED_DONE).read_text().strip() == str(cell)
    assert walk2.state() == "pending"


def test_an_mpc_cell_plans_beside_the_training_runs_one_at_a_time(tmp_path, monkeypatch):
    monkeypatch.setenv("RUNS", str(tmp_path / "runs"))
    monkeypatch.setenv("SAMPLES", "5e6")
    monkeypatch.setenv("PLAN_FILTER", "walk4_mpc walk2_mpc walk4_ours_seed1")
    monkeypatch.delenv("MPC_TASKS", raising=False)
    queue = load_queue(monkeypatch)
    queue.write_plan()
    header, *rows = queue.queue_path().read_text().splitlines()
    queue.queue_path().write_text("\n".join([header, *rows[1:], rows[0]]) + "\n")  # a queue edited by hand
    assert [e.name for e in queue.read_queue()] == ["walk4_mpc", "walk2_mpc", "walk4_ours_seed1"]
    log, planning = [], {"done": False}

    class Evaluation:  # an MPC evaluation runs until the training run has ended; the others end at once
        def __init__(self, entry):
            self.entry, self.returncode = entry, None
            log.append(f"evaluate {entry.name}")

        def poll(self):
            if self.entry.method == "mpc" and not planning["done"]:
                return None
            self.entry.eval_json.parent.mkdir(parents=True, exist_ok=True)
            self.entry.eval_json.write_text('{"success": {"rate": 1.0}}')
            self.returncode = 0
            return 0

    def train(entry):
        log.append(f"train {entry.name}")
        (entry.run_dir / "trained.ok").parent.mkdir(parents=True, exist_ok=True)
        (entry.run_dir / "trained.ok").write_text("")
        planning["done"] = True
        return True

    monkeypatch.setattr(queue, "start_eval", Evaluation)
    monkeypatch.setattr(queue, "train", train)
    assert queue.worker() == 0
    # the second MPC cell waits for the first; the training run and its evaluation do not
    assert log == ["evaluate walk4_mpc", "train walk4_ours_seed1", "evaluate walk4_ours_seed1", "evaluate walk2_mpc"]


def test_pack_splits_large_tarballs_into_parts_that_join_back(queue, tmp_path, monkeypatch):
    tree = tmp_path / "tree" / "results" / "gpu"
    tree.mkdir(parents=True)
    (tree / "noise.bin").write_bytes(bytes(range(256)) * 4000)  # ~1 MB, barely compressible
    (tree / "random.bin").write_bytes(os.urandom(300_000))
    monkeypatch.setattr(queue, "PART_BYTES", 100_000)
    (tmp_path / "out").mkdir()
    parts = queue.pack(tmp_path / "tree", tmp_path / "out" / "results.tar.gz")
    assert len(parts) >= 3 and all(p.stat().st_size <= 100_000 for p in parts)
    assert not (tmp_path / "out" / "results.tar.gz").exists()
    joined = b"".join(p.read_bytes() for p in parts)
    with tarfile.open(fileobj=io.BytesIO(joined), mode="r:gz") as tar:
        assert sorted(tar.getnames()) == ["results", "results/gpu", "results/gpu/noise.bin", "results/gpu/random.bin"]


def test_a_run_cut_off_before_its_first_checkpoint_is_kept_aside_and_started_over(queue, monkeypatch):
    queue.write_plan()
    entry = queue.read_queue()[0]
    entry.run_dir.mkdir(parents=True)
    (entry.run_dir / "config.yaml").write_text("task: walk4\n")
    calls = []
    monkeypatch.setattr(queue.subprocess, "call", lambda command, **kwargs: calls.append(command) or 0)
    assert queue.train(entry)
    assert "--resume" not in calls[0] and (entry.run_dir / "trained.ok").exists()
    (aside,) = entry.run_dir.parent.glob(f"{entry.name}.cut*")
    assert (aside / "config.yaml").read_text() == "task: walk4\n"  # the cut-off run's files are kept


def test_a_cut_off_run_comes_back_as_a_learner_checkpoint_that_resumes(queue, tmp_path):
    import subprocess

    import torch

    run = tmp_path / "run"
    train = [sys.executable, "-m", "warp_quad.train", "--device", "cpu", "--num-envs", "2", "--no-progress"]
    small = ["learner.num_steps_per_env=8", "learner.actor_hidden_dims=[16]", "learner.critic_hidden_dims=[16]"]
    subprocess.run([*train, "--max-samples", "16", "--run-dir", str(run), *small], check=True, capture_output=True)
    latest = run / "checkpoints" / "latest.pt"
    queue.learner_checkpoint(latest, tmp_path / "learner.pt")
    stripped = torch.load(tmp_path / "learner.pt", weights_only=False)
    assert stripped["env_state"] is None and set(stripped["runner"]) == {"episodes"}
    assert (tmp_path / "learner.pt").stat().st_size < latest.stat().st_size
    # the next lease puts it into a run directory and resumes: fresh worlds, the learner and counters go on
    moved = tmp_path / "next" / "checkpoints"
    moved.mkdir(parents=True)
    (tmp_path / "learner.pt").rename(moved / "latest.pt")
    done = subprocess.run(
        [*train[:3], "--resume", str(moved / "latest.pt"), "--max-samples", "32", "--no-progress"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "resuming" in done.stderr and "at iteration 1, 16 samples" in done.stderr
    assert "no environment state" in done.stderr
    resumed = torch.load(moved / "latest.pt", weights_only=False)
    assert resumed["samples"] == 32 and resumed["iteration"] == 2
    # the run says it was resumed, and how: in its checkpoints and in run_info.yaml
    import yaml

    (resume,) = resumed["resume_history"]
    assert resume["iteration"] == 1 and resume["samples"] == 16 and resume["worlds"].startswith("reset")
    assert resume["code_revision"] == git_revision()  # which code trained the part after the resume
    info = yaml.safe_load((moved.parent / "run_info.yaml").read_text())
    assert info["resumes"] == resumed["resume_history"]


def test_a_run_of_its_own_budget_trains_and_resumes_to_it(queue):
    entry = queue.Entry("walk2_ours_seed0", "table1", "walk2", "ours", 0, ["run.max_samples=1e8", "learner.gamma=0.98"])
    command = queue.train_command(entry)
    assert command[command.index("--max-samples") + 1] == "100000000"
    assert command[-1] == "learner.gamma=0.98" and not any("max_samples" in part for part in command)
    (entry.run_dir / "checkpoints").mkdir(parents=True)
    (entry.run_dir / "checkpoints" / "latest.pt").write_bytes(b"")
    resumed = queue.train_command(entry)
    assert resumed[resumed.index("--max-samples") + 1] == "100000000"
    plain = queue.Entry("walk4_ours_seed0", "table1", "walk4", "ours", 0, [])
    assert queue.train_command(plain)[queue.train_command(plain).index("--max-samples") + 1] == "5000000"


def committed_run(queue, results, group, name, entry, samples=None, learner=False, num_envs=None, **changes):
    """A run as a lease commits it: its config.yaml (the entry's, with `changes` as key=value overrides), and an
    evaluation naming `samples` and/or a learner checkpoint."""
    import json

    from warp_quad.learn.config import config_to_yaml

    changed = queue.Entry(entry.name, entry.group, entry.task, entry.method, entry.seed, [*entry.overrides])
    changed.overrides += [f"{key.replace('__', '.')}={value}" for key, value in changes.items()]
    run = results / group / name
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(config_to_yaml(queue.entry_config(changed, num_envs)))
    if samples is not None:
        (run / "eval").mkdir()
        (run / "eval" / "final_seed0.json").write_text(json.dumps({"extra": {"train_samples": samples}}))
    if learner:
        (run / "learner.pt").write_bytes(b"learner")
        (run / "metrics.csv").write_text("iteration,samples\n1,100\n")
    return run


def test_restore_goes_on_from_an_earlier_lease(queue, tmp_path):
    queue.write_plan()
    entries = {e.name: e for e in queue.read_queue()}
    earlier = tmp_path / "results" / "gpu_h100_2026-12-18"
    committed_run(queue, earlier, "table1", "walk4_ours_seed0", entries["walk4_ours_seed0"], samples=5_000_000)
    # evaluated, but below the budget, and no learner to resume
    committed_run(queue, earlier, "table1", "walk4_mappo_seed0", entries["walk4_mappo_seed0"], samples=1_000_000)
    committed_run(queue, earlier, "table1", "walk3_ours_seed0", entries["walk3_ours_seed0"], learner=True)
    assert queue.main(["restore", str(earlier)]) == 0
    assert entries["walk4_ours_seed0"].state() == "done"
    assert (entries["walk4_ours_seed0"].run_dir / queue.RESTORED_DONE).exists()
    assert entries["walk4_mappo_seed0"].state() == "pending" and not entries["walk4_mappo_seed0"].run_dir.exists()
    resumed = entries["walk3_ours_seed0"]
    assert (resumed.run_dir / "checkpoints" / "latest.pt").read_bytes() == b"learner"
    assert "--resume" in queue.train_command(resumed) and (resumed.run_dir / "metrics.csv").exists()


def test_restore_takes_a_run_by_its_config_not_by_its_folder_name(queue, tmp_path, capsys):
    queue.write_plan()
    entries = {e.name: e for e in queue.read_queue()}
    results = tmp_path / "results" / "gpu_h200_2026-12-21"
    walk4, walk3, walk2 = (entries[f"walk{k}_ours_seed0"] for k in (4, 3, 2))
    # the cell under its own name, but trained before a default changed: a study now, never the cell
    committed_run(
        queue,
        results,
        "table1",
        "walk4_ours_seed0",
        walk4,
        samples=5_000_000,
        learner=True,
        learner__entropy_coef_continuous=0.01,
    )
    # today's defaults under a study's name: that is the cell
    committed_run(
        queue,
        results,
        "std",
        "walk4_ours-tanh-ent0_seed0",
        walk4,
        samples=5_000_000,
        learner__save_interval=7,
        learner__graph_update="true",
        run__torch_threads=2,
        env__sim__nconmax=32,
        env__sim__njmax=128,
    )  # none of these learn
    committed_run(queue, results, "table1", "walk3_ours_seed0", walk3, learner=True, learner__num_mini_batches=2)
    committed_run(queue, results, "table1", "walk2_ours_seed0", walk2, samples=5_000_000, learner__gamma=0.98)
    unreadable = results / "std" / "walk1_ours-future_seed0"  # a key this code does not know: skipped, said so
    unreadable.mkdir()
    (unreadable / "config.yaml").write_text("learner:\n  a_setting_from_the_future: 1\n")
    assert queue.main(["restore", str(results)]) == 0
    said = capsys.readouterr().out
    assert f"{unreadable / 'config.yaml'}: not used" in said
    assert entries["walk4_ours_seed0"].state() == "done"
    assert "std/walk4_ours-tanh-ent0_seed0" in (walk4.run_dir / queue.RESTORED_DONE).read_text()
    assert "learner.entropy_coef_continuous 0.01 (now 0.0)" in said
    previous = entries["walk4_ours-ent0.01_seed0"]  # the old default's study is the old cell
    assert previous.state() == "done" and "table1/walk4_ours_seed0" in (previous.run_dir / "trained.ok").read_text()
    for entry, change in ((walk3, "learner.num_mini_batches 2"), (walk2, "learner.gamma 0.98")):
        assert entry.state() == "pending" and not (entry.run_dir / "checkpoints").exists()  # starts over
        assert f"{entry.name}: " in said and change in said


def test_campaign_reports_the_committed_runs_that_count_under_the_names_the_queue_gives_them(
    queue, tmp_path, monkeypatch
):
    import subprocess

    monkeypatch.delenv("SAMPLES")  # the campaign's budgets
    plan = {e.name: e for e in queue.default_plan()}
    results = tmp_path / "results" / "gpu_h200_2026-12-21"
    walk4 = plan["walk4_ours_seed0"]
    old = committed_run(
        queue,
        results,
        "table1",
        "walk4_ours_seed0",
        walk4,
        samples=50_135_040,
        num_envs=8192,
        learner__entropy_coef_continuous=0.01,
    )
    new = committed_run(queue, results, "std", "walk4_ours-tanh-ent0_seed0", walk4, samples=50_135_040, num_envs=8192)
    under = results / "failure" / "walk4_ours_seed0_under-limp"  # a Table 1 policy evaluated under failures
    (under / "eval").mkdir(parents=True)
    (under / "eval" / "final_seed0.json").write_text('{"task": "walk4"}')
    walk4_planner = list(queue.MPC_CELLS["walk4"])
    planned = mpc_evaluation(results, "walk4_mpc", "walk4", walk4_planner, 64)
    mpc_evaluation(results, "walk4_s256_probe", "walk4", walk4_planner, 16)  # later, but fewer episodes
    calls = []

    def reports(cmd, check):  # warp_quad.report's figures, in both formats
        calls.append(cmd)
        report_dir = Path(cmd[-1])
        report_dir.mkdir(parents=True, exist_ok=True)
        for name in ("figure4.png", "figure4.svg", "figure4_wall.png", "figure4_wall.svg"):
            (report_dir / name).write_text("figure")
        return subprocess.CompletedProcess(cmd, 0)

    monkeypatch.setattr(queue.subprocess, "run", reports)
    out = tmp_path / "campaign"
    assert queue.main(["campaign", str(out), str(results)]) == 0
    cells = (out / "cells.md").read_text()
    assert f"| walk4_ours_seed0 | table1 | 50,000,000 | `{new}` (50,135,040 samples) |" in cells
    assert f"| walk4_ours-ent0.01_seed0 | std | 50,000,000 | `{old}`" in cells
    assert "| walk3_ours_seed0 | table1 | 50,000,000 | not trained yet |" in cells
    assert f"| walk4_ours_seed0_under-limp | failure | — | evaluated: `{under}` |" in cells
    assert "| walk3_ours_seed0_under-lift-LF | failure | — | not evaluated yet |" in cells
    settings = "swing_lift=0.3 swing_stride=1 effort_weight=0.5"
    assert f"| walk4_mpc | mpc: `{settings}` | 64 episodes | evaluated: `{planned}` (64 episodes) |" in cells
    assert "| walk2_mpc | mpc: `support_weight=1 fall_cost=300` | 64 episodes | not evaluated yet |" in cells
    table1, study, failure = calls
    assert failure[failure.index("--runs") + 1 : failure.index("--group-by")] == [
        str(out / "failure" / "inputs" / "walk4_ours_seed0_under-limp")
    ]
    assert (out / "failure" / "inputs" / "walk4_ours_seed0_under-limp").resolve() == under.resolve()
    assert table1[table1.index("--runs") + 1 : table1.index("--group-by")] == [str(new), str(planned)]
    assert table1[-1] == str(out / "table1")
    links = out / "std" / "inputs"
    assert {p.name for p in links.iterdir()} == {"walk4_ours-ent0.01_seed0", "walk4_ours_seed0"}
    assert (links / "walk4_ours-ent0.01_seed0").resolve() == old.resolve()  # named as the queue names it
    assert study[study.index("--group-by") + 1] == "run"
    # every device call carries the tree: Figure 4's PNG is committed; the SVGs (regenerable, larger) and the
    # wall-clock figure (seconds of different cards) are not
    assert {p.name for p in (out / "table1").iterdir()} == {"figure4.png"}
    assert queue.main(["campaign", str(out), str(results)]) == 2  # an existing output is never replaced
