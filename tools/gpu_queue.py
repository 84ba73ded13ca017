"""The training queue of a GPU lease, its progress and the collection of its results (tools/gpu_session.sh calls it).

    python tools/gpu_queue.py plan        write RUNS/queue.tsv (the runs, by priority) unless it exists
    python tools/gpu_queue.py worker      run the queue: train one run at a time, evaluate each finished run in the
                                          background (at most EVAL_PARALLEL at once) while the next one trains;
                                          RUNS/progress.md holds its status table, rewritten every 10 s
    python tools/gpu_queue.py progress [--seconds S]   what is done / running, samples/s; returns after S seconds
    python tools/gpu_queue.py collect OUT  report, exported policies, CSVs, JSONs, logs -> a few tarballs in OUT
    python tools/gpu_queue.py restore DIR [DIR ...]   go on from earlier leases' committed results (after plan)
    python tools/gpu_queue.py campaign OUT DIR [DIR ...]   Table 1 / Figure 4 over the committed runs that count

Everything the stages know is in files under RUNS (default runs/gpu_session): queue.tsv, each run's directory
(config.yaml, metrics.csv, checkpoints/, train.log, trained.ok, the evaluation JSON in eval/, eval.log), so every
stage can be called twice and a fresh machine continues from what an earlier one left (a run cut off mid-way resumes
from its latest checkpoint). Settings come from the environment (see tools/gpu_session.sh): DEVICE, NUM_ENVS, SAMPLES
(when set, every run's budget), BUDGET_WALK43 / BUDGET_WALK21 (the budgets otherwise: 50e6 / 100e6), EVAL_EPISODES,
EVAL_PARALLEL, EXTRAS, MPC_TASKS (default: every task of MPC_CELLS), MPC_SETTINGS, MPC_EPISODES, PLAN_FILTER,
SAVE_INTERVAL, RUN_OVERRIDES, DRY_RUN.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import tarfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from warp_quad.utils.atomic_io import write_text_atomic  # noqa: E402  (standard library only)

TASKS = ("walk4", "walk3", "walk2", "walk1")
PART_BYTES = 15_000_000  # $OUT returns files up to 16 MB
OUT_MAX_FILES, OUT_MAX_BYTES = 8, 64_000_000


def setting(name: str, default: str) -> str:
    return os.environ.get(name, default)


DRY = setting("DRY_RUN", "0") == "1"
RUNS = Path(setting("RUNS", "runs/gpu_session_dry" if DRY else "runs/gpu_session"))
DEVICE = setting("DEVICE", "cpu" if DRY else "cuda:0")
NUM_ENVS = int(setting("NUM_ENVS", "2" if DRY else "4096"))
# every run's budget when SAMPLES is set (else each task's campaign budget: budget()); also the budget of a
# hand-written queue row without run.max_samples (Entry.samples)
SAMPLES = int(float(setting("SAMPLES", "240" if DRY else "11e6")))
EVAL_EPISODES = int(setting("EVAL_EPISODES", "2" if DRY else "300"))
EVAL_PARALLEL = int(setting("EVAL_PARALLEL", "2"))
PYTHON = setting("PYTHON", sys.executable)
SAVE_INTERVAL = setting("SAVE_INTERVAL", "")  # iterations between checkpoints (the learner's default when empty)
# key=value settings every new training run of the plan gets; only those that do not change what a run learns
# (NOT_LEARNING), so that the runs still count as the campaign's cells (a resumed run keeps its checkpoint's)
RUN_OVERRIDES = setting("RUN_OVERRIDES", "").split()


@dataclass
class Entry:
    """One line of queue.tsv: a training run (then its evaluation), or an evaluation only: method mpc (the planner),
    or method policy (the policy another entry trained, under the `evaluate` flags of its other overrides)."""

    name: str
    group: str  # table1 | std | solver | failure | choice | walk1 | mpc: the results/ folder it goes to
    # (method policy: overrides "source=<entry name>" then evaluate's flags as key=value, e.g. failure-legs=LF)
    task: str
    method: str
    seed: int
    overrides: list[str]

    @property
    def run_dir(self) -> Path:
        return RUNS / self.group / self.name

    @property
    def samples(self) -> int:
        """The run's budget: its own override of run.max_samples (for example 1e8), else the task's (budget: the
        campaign's, or SAMPLES when set), so that a line added by hand without one does not train short."""
        for item in self.overrides:
            key, _, value = item.partition("=")
            if key in ("run.max_samples", "max_samples"):
                return int(float(value))
        return budget(self.task)

    @property
    def train_overrides(self) -> list[str]:
        """The overrides but the budget (which goes to --max-samples)."""
        return [item for item in self.overrides if item.partition("=")[0] not in ("run.max_samples", "max_samples")]

    @property
    def trains(self) -> bool:
        return self.method not in ("mpc", "policy")

    @property
    def eval_json(self) -> Path:
        return self.run_dir / "eval" / "final_seed0.json"

    def state(self) -> str:
        d = self.run_dir
        if self.eval_json.exists():
            return "done"
        if (d / "eval.failed").exists() or (d / "train.failed").exists():
            return "failed"
        if (d / "eval.running").exists():
            return "evaluating"
        if not self.trains or (d / "trained.ok").exists():
            return "trained" if self.trains else "pending"
        if (d / "train.running").exists():
            return "training"
        return "pending"


# the learners before this one, as overrides of today's defaults: each study run is matched to its committed run by
# its whole config (restore), so these must spell out every setting that has changed since
PREVIOUS_BONUS = ["learner.entropy_coef_continuous=0.01"]  # the tanh head with legged_gym's bonus (to 2026-12-21)
PREVIOUS_LEARNER = ["learner.distribution=gaussian", "learner.std_mode=bounded", *PREVIOUS_BONUS]  # to 327f240
# a task's own learner settings, as warp_quad.learn.config.TASK_LEARNER_DEFAULTS has them (`train --task` applies
# those; importing that module here would load warp and newton, 4 s, into every call of this tool; a test keeps
# the two equal), spelled out on every run of the task: walk2 keeps the continuous entropy bonus
TASK_LEARNER = {"walk2": ("learner.entropy_coef_continuous=0.01",)}
# the learner comparison, right after each task's ours cell (docs/LEARNER.md): the bounded Gaussian on walk4, the
# tanh head with its continuous entropy bonus on walk4 and walk3 (trained on 2026-12-21), and walk2 without it
# (finished on 2026-12-24)
REMEDIES = {
    "walk4": (("gaussian", PREVIOUS_LEARNER), ("ent0.01", PREVIOUS_BONUS)),
    "walk3": (("ent0.01", PREVIOUS_BONUS),),
    "walk2": (("ent0", ("learner.entropy_coef_continuous=0.0",)),),
}
FAILURE_TASKS = ("fail1-lift", "fail1-limp")
# Table 1 cells evaluated under the failure tasks' schedule (issue: a leg failing mid-episode): walk4's policy with a
# random leg failing, walk3's with the failure on the leg it carries (LF)
POLICIES_UNDER_FAILURE = (("walk4_ours_seed0", ""), ("walk3_ours_seed0", "LF"))
# training with the solver capped at 4 / 6 iterations (38 % more samples/s on an H100, docs/PERFORMANCE.md): whether
# its policy also walks at 10 / 10 and in plain MuJoCo decides whether the campaign may train that way
FEWER_SOLVER_ITERATIONS = ("env.sim.solver_iterations=4", "env.sim.ls_iterations=6")
# each task's Table 1 MPC cell: the planner's settings on top of its CUDA defaults (warp_quad/mpc/config.py), the
# best of the GPU probes so far by the paper's success (docs/MPC.md): the striding prior with the effort term walks
# on walk4 (14 of 16); on walk3 and walk2 a fall cost with the support term keeps the most robots up (12 and 6 of
# 16, 2026-12-25f; the striding prior 1 of 16 on walk3, the learners' offset range 1 of 16 on walk2), none tracking;
# walk1 with the effort term (6 of 16 up, none tracking its target)
SUPPORT_AND_FALL_COST = ("support_weight=1", "fall_cost=300")
MPC_CELLS = {
    "walk4": ("swing_lift=0.3", "swing_stride=1", "effort_weight=0.5"),
    "walk3": SUPPORT_AND_FALL_COST,
    "walk2": SUPPORT_AND_FALL_COST,
    "walk1": ("effort_weight=0.5",),
}
# an MPC cell's episodes, one batch: at 256 candidates a robot, 64 robots are 16,384 planning worlds, about 10 minutes
# of a shared H100 for 20 s episodes; 300 (the learned cells' count) would be 76,800, about 40 (docs/MPC.md)
MPC_EPISODES = int(setting("MPC_EPISODES", "2" if DRY else "64"))
PLANNER_NOT_COMPARED = ("max_planning_worlds",)  # how the planning worlds are batched, not what the planner does


def budget(task: str, scale: int = 1) -> int:
    """A run's samples: SAMPLES when it is set (a short lease, the dry run), else `scale` times the campaign's budget
    for the task: BUDGET_WALK43 (50e6) for walk4, walk3 and the failure tasks, BUDGET_WALK21 (100e6) for walk2 and
    walk1, whose curves in the paper's Figure 4 take off late."""
    if DRY or "SAMPLES" in os.environ:
        return SAMPLES
    late = task in ("walk2", "walk1")
    return scale * int(float(setting("BUDGET_WALK21" if late else "BUDGET_WALK43", "100e6" if late else "50e6")))


def default_plan() -> list[Entry]:
    """The Table 1 campaign, in the order that gives the most per lease: ours on the four tasks (each followed by
    its learner comparison runs, REMEDIES), then mappo and ppo, the leg-failure tasks (ours, the Table 1 policies
    under failures, mappo and ppo), ours' second seeds and walk4's third, the studies, the baselines' second seeds,
    then the MPC cells (MPC_TASKS). Each training run carries its budget."""

    def run(
        name: str, group: str, task: str, method: str, seed: int = 0, overrides: tuple[str, ...] = (), scale: int = 1
    ) -> Entry:
        samples = budget(task, scale)  # scale: a multiple of the task's budget, for a run whose curve still rises
        text = f"{samples / 1e6:g}e6" if samples >= 1e6 else str(samples)
        every = [f"learner.save_interval={SAVE_INTERVAL}"] if SAVE_INTERVAL else []  # checkpoints for the curves
        every += RUN_OVERRIDES
        overridden = {item.partition("=")[0] for item in overrides}
        own = [item for item in TASK_LEARNER.get(task, ()) if item.partition("=")[0] not in overridden]
        return Entry(name, group, task, method, seed, [f"run.max_samples={text}", *every, *own, *overrides])

    entries = []
    for task in TASKS:
        entries.append(run(f"{task}_ours_seed0", "table1", task, "ours"))
        for remedy, overrides in REMEDIES.get(task, ()):
            entries.append(run(f"{task}_ours-{remedy}_seed0", "std", task, "ours", 0, tuple(overrides)))
    entries.append(run("walk4_ours_solver4-6_seed0", "solver", "walk4", "ours", 0, FEWER_SOLVER_ITERATIONS))
    for task in TASKS:
        for method in ("mappo", "ppo"):
            entries.append(run(f"{task}_{method}_seed0", "table1", task, method))
    for task in FAILURE_TASKS:
        entries.append(run(f"{task}_ours_seed0", "failure", task, "ours"))
    # the policies a user has today, beside the failure-trained ones: seconds each, so before the baselines' runs
    for source, legs in POLICIES_UNDER_FAILURE:
        for mode in ("lift", "limp"):
            flags = [f"failure={mode}", *([f"failure-legs={legs}"] if legs else [])]
            name = f"{source}_under-{mode}" + (f"-{legs}" if legs else "")
            entries.append(Entry(name, "failure", source.split("_")[0], "policy", 0, [f"source={source}", *flags]))
    for method in ("mappo", "ppo"):
        for task in FAILURE_TASKS:
            entries.append(run(f"{task}_{method}_seed0", "failure", task, method))
    for task in TASKS:
        entries.append(run(f"{task}_ours_seed1", "table1", task, "ours", 1))
    # a third walk4 seed (2.5 minutes): the walk4 cell's evaluation curve, the learner issue's samples to 95 %, was
    # lost with seed 0's checkpoints and cut off with seed 1's lease
    entries.append(run("walk4_ours_seed2", "table1", "walk4", "ours", 2))
    # and a second walk4 / ppo seed (2.2 minutes), for the same measure: the first one's curve was cut off with its
    # lease, and the learner issue asks for it on walk4 and walk3 for ours, mappo and ppo
    entries.append(run("walk4_ppo_seed1", "table1", "walk4", "ppo", 1))
    if setting("EXTRAS", "1") == "1":
        entries.append(run("walk3_ours-gaussian_seed0", "std", "walk3", "ours", 0, tuple(PREVIOUS_LEARNER)))
        for task in ("walk2", "walk1"):  # the RMP choice ablation: what the paper credits for beating MAPPO
            for choice in ("random", "target", "collision"):
                override = (f"env.action.choice={choice}",)
                entries.append(run(f"{task}_ours_choice-{choice}_seed0", "choice", task, "ours", 0, override))
        end_on_contact = ("env.task.end_on_penalised_contact=true",)
        entries.append(run("walk1_ours_endcontact_seed0", "walk1", "walk1", "ours", 0, end_on_contact))
        heavier_contact = ("env.task.reward_weights.contact_penalty=-5.0",)
        entries.append(run("walk1_ours_contact5_seed0", "walk1", "walk1", "ours", 0, heavier_contact))
        # termination after a 2 s grace: ending at the first touch ends every episode on the four-legged spawn,
        # before the robot can rise onto its leg (0 % in 2026-12-25b)
        grace = (*end_on_contact, "env.task.penalised_contact_grace_s=2.0")
        entries.append(run("walk1_ours_endcontact-grace2_seed0", "walk1", "walk1", "ours", 0, grace))
        # the heavier penalty with a knee down ending the episode: contact5 lies on its LH thigh (2026-12-25b)
        kneeling_ends = (*heavier_contact, "env.task.end_on_thigh_contact=true")
        entries.append(run("walk1_ours_contact5-kneel_seed0", "walk1", "walk1", "ours", 0, kneeling_ends))
        # second seeds of the two baselines that beat ours with one seed each (walk2 / mappo by 2.2 points, walk1 /
        # ppo by 4.3): whether that is the method or the seed
        entries.append(run("walk2_mappo_seed1", "table1", "walk2", "mappo", 1))
        entries.append(run("walk1_ppo_seed1", "table1", "walk1", "ppo", 1))

        # ending on a kneel made dying the cheapest way out of the spawn's contact penalty (0.3 s episodes,
        # 2026-12-25c): a fall now costs the robot something. On the CPU (results/cpu_fall_penalty_2026-12-25/) a
        # charge of 200 only slowed the collapse of the episodes; 500 and 1000 held them at 70-100 steps
        def kneeling_ends_and_a_fall_costs(weight: int, charge: int, scale: int = 1) -> Entry:
            overrides = (f"env.task.reward_weights.contact_penalty=-{weight}.0", "env.task.end_on_thigh_contact=true")
            overrides += (f"env.task.reward_weights.fall=-{charge}.0",)
            longer = f"-x{scale}" if scale > 1 else ""  # a multiple of the task's budget
            name = f"walk1_ours_contact{weight}-kneel-fall{charge}{longer}_seed0"
            return run(name, "walk1", "walk1", "ours", 0, overrides, scale)

        entries += [kneeling_ends_and_a_fall_costs(5, charge) for charge in (500, 1000)]
        # and walk1 / mappo's (below ours with seed 0; a seed 1 trained to 11M by mistake reached 99.3 %, 2026-12-25d)
        entries.append(run("walk1_mappo_seed1", "table1", "walk1", "mappo", 1))
        # the grace run's episodes end on the first touch after 2 s, at no cost: the same with a touch costing 500
        grace_fall = (*grace, "env.task.reward_weights.fall=-500.0")
        entries.append(run("walk1_ours_endcontact-grace2-fall500_seed0", "walk1", "walk1", "ours", 0, grace_fall))
        # with a fall charged the robot stands on its foot again but taps with the front feet, 19 % of the steps
        # all through the episode (2026-12-25e): heavier penalties, with the charge scaled so that dying at the
        # spawn stays dearer than rising (neither collapsed in 40 CPU iterations, cpu_fall_penalty_2026-12-25)
        entries += [kneeling_ends_and_a_fall_costs(weight, charge) for weight, charge in ((20, 4000), (10, 2000))]
        # walk1 / ours and mappo fall 4-7 points from their 100 % peak by 100M while ppo, whose noise shrinks a third
        # as fast (env-action noise 0.23 at 100M against 0.08), does not (results/campaign/table1/curves.md): the
        # same run with the Gaussian's std held at 0.1 or more
        floor = ("learner.std_mode=bounded", "learner.min_std=0.1")
        entries.append(run("walk1_ours-minstd0.1_seed0", "std", "walk1", "ours", 0, floor))

        # the solver capped at 4 / 6 iterations on the tasks with the most contact changes first: walk4's policy
        # trained that way walks at 10 / 10 too (2026-12-24), and if walk1's and walk2's do, every later run trains
        # faster (+38 % for walk4 at 8,192 worlds on an H100), these two included (the cheapest of what is left)
        def fewer_solver_iterations(task: str) -> Entry:
            return run(f"{task}_ours_solver4-6_seed0", "solver", task, "ours", 0, FEWER_SOLVER_ITERATIONS)

        entries += [fewer_solver_iterations(task) for task in ("walk1", "walk2")]
        # walk2 tracks with the continuous entropy bonus (97 %) and not without it (46 %), but the bonus holds its
        # noise up (std of u 0.50 -> 0.65 at 100M, 2026-12-21): the bonus falling to 0 by half the budget, so that the
        # noise can shrink once the step is found
        decay = ("learner.entropy_coef_continuous=0.01", "learner.entropy_decay_samples=50e6")
        entries.append(run("walk2_ours-entdecay50M_seed0", "std", "walk2", "ours", 0, decay))
        # walk1 at 4 / 6 trained 18.6 % faster and peaked at 100 % (17.7-41.3M) but fell to 89 % by 100M as its std
        # shrank to 0.05, as the default walk1 runs do (2026-12-25g): 4 / 6 with the floor that held walk1 at 99.7 %
        both = (*FEWER_SOLVER_ITERATIONS, *floor)
        entries.append(run("walk1_ours_solver4-6-minstd0.1_seed0", "solver", "walk1", "ours", 0, both))
        # walk3, the task whose 10 / 10 policy lost most at 4 / 6 (89.1 % on the CPU, docs/ENVIRONMENT.md), is the
        # one task not yet trained there
        entries.append(fewer_solver_iterations("walk3"))
        # the floor kept walk1 / ours at 99.7 % to the end (best - final 1.3 points, 2026-12-25f): whether it does
        # on the other tasks (walk2 / ours is 1.5 points below mappo), with another seed and for mappo before it
        # becomes the default and the cells are trained again with it
        entries.append(run("walk2_ours-minstd0.1_seed0", "std", "walk2", "ours", 0, floor))
        entries.append(run("walk1_ours-minstd0.1_seed1", "std", "walk1", "ours", 1, floor))
        entries.append(run("walk1_mappo-minstd0.1_seed0", "std", "walk1", "mappo", 0, floor))
        entries += [run(f"{task}_ours-minstd0.1_seed0", "std", task, "ours", 0, floor) for task in ("walk3", "walk4")]
        # twenty times the penalty with a fall charged 4000 still closes in on its target at 100M (mean planar distance
        # 0.96 -> 0.19 m along its curve, tracking 4 %; 2026-12-25f): the same run to twice the budget
        entries.append(kneeling_ends_and_a_fall_costs(20, 4000, scale=2))
    # the MPC cells last: a planner beside the queue halves its speed (docs/PERFORMANCE.md, 2026-12-25), and on walk3,
    # walk2 and walk1 the 16-episode probes that stand for the cells until then show a planner that does not do the
    # task, which more episodes would only measure more tightly
    for task in setting("MPC_TASKS", " ".join(MPC_CELLS)).split():  # MPC_SETTINGS replaces the cells' settings
        planner = setting("MPC_SETTINGS", "").split() or list(MPC_CELLS.get(task, ()))
        entries.append(Entry(f"{task}_mpc", "mpc", task, "mpc", 0, planner))
    only = setting("PLAN_FILTER", "").split()  # e.g. "walk4_ours_seed0 walk2_": keep entries whose name holds one
    return [e for e in entries if not only or any(part in e.name for part in only)]


def queue_path() -> Path:
    return RUNS / "queue.tsv"


def run_overrides_error() -> str | None:
    """Why RUN_OVERRIDES cannot go onto every run, or None: each item must set one of NOT_LEARNING."""
    for item in RUN_OVERRIDES:
        key = item.partition("=")[0]
        if "=" not in item or key not in NOT_LEARNING:
            allowed = ", ".join(NOT_LEARNING)
            return f"RUN_OVERRIDES item {item!r}: only key=value of {allowed} (they do not change what a run learns)"
    return None


def write_plan() -> None:
    path = queue_path()
    if path.exists():
        print(f"{path} exists ({len(read_queue())} entries); edit it to change the queue")
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    plan = default_plan()
    lines = ["# name\tgroup\ttask\tmethod\tseed\toverrides (space separated); runs top to bottom, edit freely"]
    lines += ["\t".join([e.name, e.group, e.task, e.method, str(e.seed), " ".join(e.overrides)]) for e in plan]
    write_text_atomic(path, "\n".join(lines) + "\n")
    total = sum(e.samples for e in plan if e.trains)
    print(f"wrote {path}: {len(lines) - 1} entries, {total:,} training samples in all at {NUM_ENVS} worlds")


def read_queue() -> list[Entry]:
    entries = []
    for number, line in enumerate(queue_path().read_text().splitlines(), start=1):
        if not line.strip() or line.startswith("#"):
            continue
        fields = line.split("\t")
        if len(fields) < 5:
            print(f"{queue_path()}:{number}: needs 5-6 tab-separated fields, skipped: {line!r}", file=sys.stderr)
            continue
        overrides = fields[5].split() if len(fields) > 5 else []
        entries.append(Entry(fields[0], fields[1], fields[2], fields[3], int(fields[4]), overrides))
    return entries


# ------------------------------------------------------------------------------------------------ worker


def train_command(entry: Entry) -> list[str]:
    latest = entry.run_dir / "checkpoints" / "latest.pt"
    if latest.exists():  # an earlier lease (or a failed try) got this far: continue, do not start over
        return [
            PYTHON,
            "-m",
            "warp_quad.train",
            "--resume",
            str(latest),
            "--max-samples",
            str(entry.samples),
            "--no-progress",
        ]
    return [PYTHON, "-m", "warp_quad.train", *train_arguments(entry)]


def train_arguments(entry: Entry, num_envs: int | None = None) -> list[str]:
    """warp_quad.train's arguments for the entry's run from its start (at NUM_ENVS worlds unless given)."""
    return [
        "--task",
        entry.task,
        "--method",
        entry.method,
        "--seed",
        str(entry.seed),
        "--device",
        DEVICE,
        "--num-envs",
        str(num_envs or NUM_ENVS),
        "--max-samples",
        str(entry.samples),
        "--run-dir",
        str(entry.run_dir),
        "--no-progress",
        *entry.train_overrides,
    ]


def trained_policy(name: str) -> Path:
    """The checkpoint of the queue's entry `name`: trained in this lease, or the committed run restore found."""
    entry = next(e for e in read_queue() if e.name == name)
    latest = entry.run_dir / "checkpoints" / "latest.pt"
    done = entry.run_dir / RESTORED_DONE
    return ROOT / done.read_text().strip() / "policy.pt" if not latest.exists() and done.exists() else latest


def eval_command(entry: Entry) -> list[str]:
    if entry.trains:
        source = ["--checkpoint", str(entry.run_dir / "checkpoints" / "latest.pt")]
    elif entry.method == "policy":
        name = entry.overrides[0].partition("=")[2]
        flags = [arg for item in entry.overrides[1:] for arg in ("--" + item.partition("=")[0], item.partition("=")[2])]
        source = ["--checkpoint", str(trained_policy(name)), *flags]
    else:
        planner = [arg for item in entry.overrides for arg in ("--mpc", item)]
        source = ["--policy", "mpc", "--task", entry.task, *planner]
    command = [
        PYTHON,
        "-m",
        "warp_quad.evaluate",
        *source,
        "--episodes",
        str(MPC_EPISODES if entry.method == "mpc" else EVAL_EPISODES),
        "--device",
        DEVICE,
        "--seed",
        "0",
        "--out",
        str(entry.eval_json),
    ]
    if DRY:  # short episodes; a failure task's must outlast its failure window (3-15 s)
        seconds = "15.5" if entry.task.startswith("fail") or entry.method == "policy" else "0.2"
        command += ["--episode-seconds", seconds, "--batch-size", str(EVAL_EPISODES)]
    return command


CURVE_EVERY = int(setting("CURVE_EVERY", "0"))  # > 0: also evaluate every K-th checkpoint (tools/eval_curve.py)


def curve_command(entry: Entry) -> list[str] | None:
    if CURVE_EVERY <= 0 or not entry.trains:
        return None
    return [
        PYTHON,
        str(ROOT / "tools" / "eval_curve.py"),
        str(entry.run_dir),
        "--episodes",
        str(EVAL_EPISODES),
        "--device",
        DEVICE,
        "--every",
        str(CURVE_EVERY),
    ]


def start_eval(entry: Entry) -> subprocess.Popen:
    entry.run_dir.mkdir(parents=True, exist_ok=True)
    (entry.run_dir / "eval.running").write_text(str(time.time()))
    log = open(entry.run_dir / "eval.log", "a")
    print(f"[{time.strftime('%H:%M:%S')}] evaluate {entry.name}", flush=True)
    command = eval_command(entry)
    curve = curve_command(entry)
    if curve is not None:  # the final evaluation first (it marks the run done), then the curve
        command = ["bash", "-c", f"{subprocess.list2cmdline(command)} && {subprocess.list2cmdline(curve)}"]
    return subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=ROOT)


def finish_eval(entry: Entry, process: subprocess.Popen) -> None:
    (entry.run_dir / "eval.running").unlink(missing_ok=True)
    if process.returncode != 0 or not entry.eval_json.exists():
        (entry.run_dir / "eval.failed").write_text(f"exit status {process.returncode}\n")
    print(f"[{time.strftime('%H:%M:%S')}] evaluated {entry.name}: exit status {process.returncode}", flush=True)


def train(entry: Entry) -> bool:
    d = entry.run_dir
    if (d / "config.yaml").exists() and not (d / "checkpoints" / "latest.pt").exists():
        # cut off before its first checkpoint: train refuses to overwrite a run, so keep it aside and start over
        aside = d.with_name(f"{d.name}.cut{int(time.time())}")
        d.rename(aside)
        print(f"[{time.strftime('%H:%M:%S')}] {entry.name}: moved a run without checkpoint to {aside}", flush=True)
    d.mkdir(parents=True, exist_ok=True)
    (d / "train.running").write_text(str(time.time()))
    print(f"[{time.strftime('%H:%M:%S')}] train {entry.name}: {' '.join(train_command(entry)[2:])}", flush=True)
    with open(d / "train.log", "a") as log:
        rc = subprocess.call(
            train_command(entry), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=ROOT
        )
    (d / "train.running").unlink(missing_ok=True)
    if rc == 0:
        (d / "trained.ok").write_text("")
    else:
        (d / "train.failed").write_text(f"exit status {rc}\n")
    print(f"[{time.strftime('%H:%M:%S')}] trained {entry.name}: exit status {rc}", flush=True)
    return rc == 0


def worker() -> int:
    """Run queue.tsv top to bottom (re-read after every run, so it can be edited while the worker runs)."""
    (RUNS / "worker.pid").write_text(f"{os.getpid()}\n")
    for entry in read_queue():  # marks a machine that died mid-way left behind; their work resumes
        for marker in ("train.running", "eval.running"):
            (entry.run_dir / marker).unlink(missing_ok=True)
    evaluations: dict[str, tuple[Entry, subprocess.Popen]] = {}

    # an MPC cell plans beside the training runs in a slot of its own, one at a time: a planner evaluation takes
    # minutes, and it must not hold up the runs behind it nor their evaluations (EVAL_PARALLEL counts those)
    def planning() -> int:
        return sum(entry.method == "mpc" for entry, _ in evaluations.values())

    def reap(block_until_below: int) -> None:
        while True:
            for name, (entry, process) in list(evaluations.items()):
                if process.poll() is not None:
                    finish_eval(entry, process)
                    del evaluations[name]
            if len(evaluations) - planning() < block_until_below:
                return
            time.sleep(1.0)

    last_written = 0.0
    while True:
        reap(block_until_below=10**9)
        if time.time() - last_written > 10.0:
            write_progress()
            last_written = time.time()
        pending = [e for e in read_queue() if e.state() in ("pending", "trained") and e.name not in evaluations]
        if not pending:
            if not evaluations:
                break
            time.sleep(1.0)
            continue
        startable = [e for e in pending if e.method != "mpc" or not planning()]
        if not startable:  # only MPC cells left, one planning
            time.sleep(1.0)
            continue
        entry = startable[0]
        if entry.state() == "pending" and entry.trains and not train(entry):
            continue
        reap(block_until_below=EVAL_PARALLEL)
        evaluations[entry.name] = (entry, start_eval(entry))
    print(f"[{time.strftime('%H:%M:%S')}] queue finished", flush=True)
    write_progress()
    (RUNS / "worker.pid").unlink(missing_ok=True)
    return 0


# ------------------------------------------------------------------------------------------------ progress


def last_row(run_dir: Path) -> dict:
    path = run_dir / "metrics.csv"
    if not path.exists():
        return {}
    rows = list(csv.DictReader(path.read_text().splitlines()))
    return rows[-1] if rows else {}


def rate_text(samples_per_s: float) -> str:
    return f"{samples_per_s / 1e3:.0f}k" if samples_per_s >= 1e4 else f"{samples_per_s:.0f}"


def status_lines() -> list[str]:
    lines = [
        "| run | state | samples | samples/s | train success | eval success | penalised contact |",
        "|---|---|---|---|---|---|---|",
    ]
    for entry in read_queue():
        row = last_row(entry.run_dir)
        samples = (
            "—"
            if not row
            else (
                f"{float(row['samples']) / 1e6:.1f}M"
                if float(row["samples"]) >= 1e5
                else f"{float(row['samples']):.0f}"
            )
        )
        rate = rate_text(float(row["samples_per_s"])) if row else "—"
        success = (
            f"{float(row['success_fraction']):.2f}" if row.get("success_fraction", "nan") != "nan" and row else "—"
        )
        evaluated = contact = "—"
        if entry.eval_json.exists():
            record = json.loads(entry.eval_json.read_text())
            evaluated = f"{100 * record['success']['rate']:.1f}%"
            leg_contact = record.get("leg_contact") or {}
            if leg_contact.get("penalised_any") is not None:
                contact = f"{100 * leg_contact['penalised_any']:.1f}%"
        lines.append(f"| {entry.name} | {entry.state()} | {samples} | {rate} | {success} | {evaluated} | {contact} |")
    return lines


def write_progress() -> None:
    """RUNS/progress.md: the status table with the time it was written (what `progress` prints, for `cat`)."""
    path = RUNS / "progress.md"
    write_text_atomic(path, f"written {time.strftime('%H:%M:%S')}\n\n" + "\n".join(status_lines()) + "\n")


def queue_alive() -> bool:
    """The queue job (waiting for check / bench, or its worker running) is alive."""
    for name in ("worker.pid", "queue.pid"):
        path = RUNS / name
        if not path.exists():
            continue
        try:
            os.kill(int(path.read_text().split()[0]), 0)
            return True
        except (ProcessLookupError, PermissionError, ValueError):
            continue
    return False


def progress(seconds: float, every: float = 30.0) -> int:
    """Print the queue's status now, a one-line summary every `every` s, and the status again at the end."""
    start = time.time()
    print("\n".join(status_lines()), flush=True)
    if seconds <= 0:  # one table: a second one read a moment later can repeat a training run's row
        return 0
    while time.time() - start < seconds:
        if not queue_alive():
            print("the queue is not running", flush=True)
            break
        time.sleep(min(every, max(0.0, seconds - (time.time() - start))))
        states = [e.state() for e in read_queue()]
        running = [e for e in read_queue() if e.state() == "training"]
        rate = last_row(running[0].run_dir).get("samples_per_s", "") if running else ""
        print(
            f"[{time.strftime('%H:%M:%S')}] "
            + ", ".join(f"{s} {states.count(s)}" for s in sorted(set(states)))
            + (f"; {running[0].name} at {rate_text(float(rate))} samples/s" if rate else ""),
            flush=True,
        )
    print("\n".join(status_lines()), flush=True)
    return 0


# ------------------------------------------------------------------------------------------------ collect

RUN_FILES = ("config.yaml", "run_info.yaml", "metrics.csv", "train.log", "eval.log")


def collect(out: Path) -> int:
    """The results/gpu tree (as it is to be committed) in a staging folder, packed into a few tarballs in `out`."""
    sys.path.insert(0, str(ROOT))
    from warp_quad.learn.checkpoint import export_policy

    stage = RUNS / "collect"
    shutil.rmtree(stage, ignore_errors=True)
    # each tree extracts from the repository root into results/gpu (tar xzf results.tar.gz)
    results = stage / "results_tree" / "results" / "gpu"
    policies = stage / "policies_tree" / "results" / "gpu"
    for entry in read_queue():
        if not entry.run_dir.exists() or (entry.run_dir / RESTORED_DONE).exists():
            continue
        target = results / entry.group / entry.name
        target.mkdir(parents=True, exist_ok=True)
        for name in RUN_FILES:
            if (entry.run_dir / name).exists():
                shutil.copy2(entry.run_dir / name, target / name)
        for evaluation in (entry.run_dir / "eval").glob("*.json"):  # the final one and the curve
            (target / "eval").mkdir(exist_ok=True)
            shutil.copy2(evaluation, target / "eval" / evaluation.name)
        latest = entry.run_dir / "checkpoints" / "latest.pt"
        if latest.exists():
            (policies / entry.group / entry.name).mkdir(parents=True, exist_ok=True)
            export_policy(latest, policies / entry.group / entry.name / "policy.pt", actor_only=True)
            if not (entry.run_dir / "trained.ok").exists():  # cut off: the next lease resumes the learner
                learner_checkpoint(latest, policies / entry.group / entry.name / "learner.pt")
    for evaluation in (RUNS / "mpc").glob("*/eval/*.json"):  # the mpc stage's, queued or not
        if (evaluation.parent.parent / RESTORED_DONE).exists():  # a committed cell restore took: not a new one
            continue
        target = results / "mpc" / evaluation.parent.parent.name
        (target / "eval").mkdir(parents=True, exist_ok=True)
        shutil.copy2(evaluation, target / "eval" / evaluation.name)
        if (evaluation.parent.parent / "eval.log").exists():
            shutil.copy2(evaluation.parent.parent / "eval.log", target / "eval.log")
    bench = RUNS / "bench"
    if bench.exists():
        shutil.copytree(bench, results / "bench", dirs_exist_ok=True)
    for log in RUNS.glob("*.log"):
        (results / "logs").mkdir(parents=True, exist_ok=True)
        shutil.copy2(log, results / "logs" / log.name)
    if queue_path().exists():
        shutil.copy2(queue_path(), results / "queue.tsv")
    (results / "status.md").parent.mkdir(parents=True, exist_ok=True)
    (results / "status.md").write_text("\n".join(status_lines()) + "\n")
    report(results)

    out.mkdir(parents=True, exist_ok=True)
    written = pack(stage / "results_tree", out / "results.tar.gz") + pack(
        stage / "policies_tree", out / "policies.tar.gz"
    )
    total = sum(p.stat().st_size for p in written)
    print(f"collected into {out}: " + ", ".join(f"{p.name} ({p.stat().st_size / 1e6:.1f} MB)" for p in written))
    if len(written) > OUT_MAX_FILES or total > OUT_MAX_BYTES:
        print(
            f"WARNING: {len(written)} files / {total / 1e6:.1f} MB exceed what $OUT returns "
            f"({OUT_MAX_FILES} files, {OUT_MAX_BYTES / 1e6:.0f} MB): fetch in two calls (OUT_PART=policies)",
            flush=True,
        )
    table = results / "report" / "table1.md"
    if table.exists():
        print(table.read_text())
    return 0


# settings that do not change what a run learns: a committed run with other values of these still counts
NOT_LEARNING = (
    "run.max_samples",
    "run.run_dir",
    "run.progress",
    "run.torch_threads",
    "run.episode_window",
    "env.device",
    "learner.save_interval",
    "learner.graph_update",
    "learner.graph_act",
    # buffer capacities: they change the physics only where a world overflows them, which the env counts and
    # resets (metrics.csv contact_overflows); trained walking and falling robots use at most 28 contacts and 27
    # constraint rows per world (results/cpu_contacts_2026-12-24/)
    "env.sim.nconmax",
    "env.sim.njmax",
)


def entry_config(entry: Entry, num_envs: int | None = None):
    """The TrainConfig the entry trains with today, resolved as warp_quad.train resolves its command line."""
    from warp_quad import train

    return train.resolve_config(train.build_parser().parse_intermixed_args(train_arguments(entry, num_envs)))


def stored_config(run: Path):
    """A committed run's TrainConfig (its config.yaml, completed as every reader of a stored config does), or None."""
    from warp_quad.learn.config import TrainConfig, complete_stored_config, update_from_dict
    from warp_quad.utils.config import load_yaml

    path = run / "config.yaml"
    if not path.exists():
        return None
    return update_from_dict(TrainConfig(), complete_stored_config(load_yaml(path)), source=str(path))


def committed_runs(sources: list[Path]) -> list[tuple[Path, object]]:
    """(run directory, its TrainConfig) of every training run in the results trees, in the order of `sources`."""
    from warp_quad.utils.config import ConfigError

    runs = []
    for source in sources:
        for run in sorted(source.glob("*/*/config.yaml")):
            try:
                cfg = stored_config(run.parent)
            except ConfigError as err:  # a config this code cannot read is no run it can go on from
                print(f"{run}: not used ({err})")
                continue
            if cfg is not None:
                runs.append((run.parent, cfg))
    return runs


def take_evaluation(entry: Entry, run: Path) -> None:
    """The entry is done with the committed `run`'s final evaluation (named in RESTORED_DONE for trained_policy)."""
    entry.eval_json.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(run / "eval" / "final_seed0.json", entry.eval_json)
    (entry.run_dir / RESTORED_DONE).write_text(f"{run}\n")


def restore(sources: list[Path]) -> int:
    """Go on from earlier leases: a queue entry takes the last run in `sources` (results trees as collect packs and
    the repository keeps them, results/gpu_<card>_<date>/) trained with the entry's config, whatever its folder's
    name (only the NOT_LEARNING settings may differ: a change of a default makes the older runs studies, never
    cells). A run evaluated at the entry's budget or more is done (its evaluation is copied, and collect leaves it
    out: it is committed already); a run cut off (its learner.pt) resumes from that learner checkpoint in fresh
    worlds, with its metrics.csv continued; anything else starts over."""
    runs = committed_runs(sources)
    for entry in read_queue():
        if entry.method == "policy" and entry.state() == "pending":  # an evaluation an earlier lease made
            found = committed_evaluation(entry, sources)
            if found:
                take_evaluation(entry, found)
                print(f"{entry.name}: evaluated in {found}")
            continue
        if entry.method == "mpc" and entry.state() == "pending":  # a cell evaluated at its episodes or more
            found = [run for episodes, run in planner_evaluations(entry, sources) if episodes >= MPC_EPISODES]
            if found:
                take_evaluation(entry, found[-1])
                print(f"{entry.name}: evaluated in {found[-1]}")
            continue
        if not entry.trains or entry.state() != "pending":
            continue
        done, resumable, note = committed_match(entry, runs)
        if note:
            print(note)
        if done:
            take_evaluation(entry, done)
            (entry.run_dir / "trained.ok").write_text(f"{done}\n")
            print(f"{entry.name}: done in {done} ({trained_samples(done):,} samples)")
        elif resumable:
            (entry.run_dir / "checkpoints").mkdir(parents=True, exist_ok=True)
            shutil.copy2(resumable / "learner.pt", entry.run_dir / "checkpoints" / "latest.pt")
            for name in ("metrics.csv", "run_info.yaml"):
                if (resumable / name).exists():
                    shutil.copy2(resumable / name, entry.run_dir / name)
            print(f"{entry.name}: resumes from {resumable / 'learner.pt'}")
    return 0


def committed_evaluation(entry: Entry, sources: list[Path]) -> Path | None:
    """The last of `sources` holding a policy entry's evaluation (GROUP/NAME/eval/final_seed0.json), or None."""
    found = [s / entry.group / entry.name for s in sources]
    found = [run for run in found if (run / "eval" / "final_seed0.json").exists()]
    return found[-1] if found else None


def planner_evaluations(entry: Entry, sources: list[Path]) -> list[tuple[int, Path]]:
    """(episodes, folder) of every committed MPC evaluation (SOURCE/mpc/*/eval/final_seed0.json, a queued cell's or a
    probe's) of the entry's task at the entry's planner settings, oldest first: seed 0, randomisation on, the task's
    own episode length, and every planner setting as the CUDA defaults with the entry's overrides make it (a setting
    a record predates counts at its default, which is the planner before that setting existed)."""
    from warp_quad.mpc.config import apply_overrides, for_device, to_record

    expected = to_record(apply_overrides(for_device("cuda:0"), list(entry.overrides)))
    defaults = to_record(for_device("cuda:0"))
    found = []
    for source in sources:
        for path in sorted((source / "mpc").glob("*/eval/final_seed0.json")):
            record = json.loads(path.read_text())
            extra = record.get("extra", {})
            planner = extra.get("planner") or {}
            same = all(
                planner.get(key, defaults[key]) == value
                for key, value in expected.items()
                if key not in PLANNER_NOT_COMPARED
            )
            protocol = record.get("randomization", False) and not extra.get("episode_seconds_override", False)
            if same and protocol and record.get("task") == entry.task and record.get("seed") == 0:
                found.append((int(record.get("episodes", 0)), path.parent.parent))
    return found


def committed_match(entry: Entry, runs: list[tuple[Path, object]], num_envs: int | None = None):
    """(the last of `runs` trained with the entry's config to its budget or more, the last one with a learner
    checkpoint to resume, a note when the run under the entry's own name was trained with other settings)."""
    expected = entry_config(entry, num_envs)
    same = [run for run, cfg in runs if not config_differences(expected, cfg)]
    note = None
    namesake = [(run, cfg) for run, cfg in runs if run.parts[-2:] == (entry.group, entry.name)]
    if namesake and namesake[-1][0] not in same:
        run, cfg = namesake[-1]
        changed = ", ".join(f"{key} {then!r} (now {now!r})" for key, now, then in config_differences(expected, cfg))
        note = f"{entry.name}: {run} was trained with other settings ({changed}): not used"
    done = [run for run in same if trained_samples(run) >= entry.samples]
    resumable = [run for run in same if (run / "learner.pt").exists()]
    return (done[-1] if done else None), (resumable[-1] if resumable else None), note


def campaign(out: Path, sources: list[Path], num_envs: int) -> int:
    """Table 1 and Figure 4 as the committed leases stand: for each training run of the campaign (default_plan),
    the committed run that restore would count as done (its config, budget and seed), and for each evaluation of a
    trained policy (method `policy`, the Table 1 policies under failures) the last lease that made it, for each MPC
    cell (MPC_CELLS) the committed evaluation of its planner settings with the most episodes; one report
    per group (`warp_quad.report`: OUT/table1 grouped by method, each study grouped by run) and OUT/cells.md naming
    where every cell comes from. Nothing in OUT is replaced: it must not exist yet."""
    if out.exists():
        print(f"{out} exists: give a new directory (nothing is overwritten)", file=sys.stderr)
        return 2
    runs = committed_runs(sources)
    rows, chosen, planned = [], {}, []
    for entry in default_plan():
        if entry.method == "mpc":  # the MPC column: the cell's evaluation with the most episodes, the latest of equals
            found = planner_evaluations(entry, sources)
            best = max(reversed(found), key=lambda item: item[0]) if found else None
            if best:
                planned.append((entry.name, best[1]))
            settings = " ".join(entry.overrides) or "the CUDA defaults"
            where = f"evaluated: `{best[1]}` ({best[0]} episodes)" if best else "not evaluated yet"
            rows.append(f"| {entry.name} | mpc: `{settings}` | {MPC_EPISODES} episodes | {where} |")
            continue
        if entry.method == "policy":  # a Table 1 policy under another task's setting: its evaluation is the row
            found = committed_evaluation(entry, sources)
            if found:
                chosen.setdefault(entry.group, []).append((entry.name, found))
            where = f"evaluated: `{found}`" if found else "not evaluated yet"
            rows.append(f"| {entry.name} | {entry.group} | — | {where} |")
            continue
        if not entry.trains:
            continue
        done, resumable, _ = committed_match(entry, runs, num_envs)
        if done:
            chosen.setdefault(entry.group, []).append((entry.name, done))
            where = f"`{done}` ({trained_samples(done):,} samples)"
        else:
            where = f"partial: `{resumable}`" if resumable else "not trained yet"
        rows.append(f"| {entry.name} | {entry.group} | {entry.samples:,} | {where} |")
    out.mkdir(parents=True)
    lines = [
        "# The campaign's runs as the committed leases stand",
        "",
        f"`python tools/gpu_queue.py campaign {out} {' '.join(map(str, sources))}` ({num_envs} worlds, today's"
        " defaults): a run counts when its config is the one the queue trains now (tools/gpu_queue.py restore).",
        "",
        "| run | group | budget | committed run |",
        "|---|---|---|---|",
        *rows,
    ]
    write_text_atomic(out / "cells.md", "\n".join(lines) + "\n")
    for group, prefixes in STUDIES.items():  # a study sets its runs beside the Table 1 cells they vary
        if group in chosen:
            chosen[group] += [(name, run) for name, run in chosen.get("table1", []) if name.startswith(prefixes)]
    if planned:  # after the studies took their Table 1 cells: a study compares learned runs
        chosen.setdefault("table1", []).extend(planned)
    status = 0
    for group, cells in chosen.items():
        if group == "table1":
            command = ["--runs", *(str(run) for _, run in cells), "--group-by", "method"]
        else:  # a study's rows are named after its runs: links named as the queue names them, not as committed
            links = out / group / "inputs"  # not "runs": .gitignore keeps runs/ out of the repository
            links.mkdir(parents=True)
            for name, run in cells:
                (links / name).symlink_to(os.path.relpath(run.resolve(), links))
            command = ["--runs", *(str(links / name) for name, _ in cells), "--group-by", "run"]
        command = [PYTHON, "-m", "warp_quad.report", *command, "--out", str(out / group)]
        status = max(status, subprocess.run(command, check=False).returncode)
        # every call to the GPU carries the tree: no vector copies, and no wall-clock figure, whose seconds come from
        # leases on different cards (each lease's report keeps its own)
        for figure in [*(out / group).glob("*.svg"), out / group / "figure4_wall.png"]:
            figure.unlink(missing_ok=True)
    print(f"wrote {out}/cells.md and the reports of {', '.join(chosen) or 'no group'}")
    return status


def trained_samples(run: Path) -> int:
    """The samples a committed run's final evaluation names (0 without one)."""
    final = run / "eval" / "final_seed0.json"
    return int(json.loads(final.read_text()).get("extra", {}).get("train_samples", 0)) if final.exists() else 0


def config_differences(expected, stored) -> list[tuple[str, object, object]]:
    from warp_quad.learn.launch import config_differences as differences

    return differences(expected, stored, NOT_LEARNING)


RESTORED_DONE = "restored.ok"  # a run an earlier lease finished: its results are committed, collect skips it


def learner_checkpoint(latest: Path, out: Path) -> None:
    """`latest` without the env snapshot and the last observations (a few MB instead of tens): resuming it
    continues the learner (policy, optimiser, normalisers, counters) in freshly reset worlds."""
    from warp_quad.learn.checkpoint import load_checkpoint, save_checkpoint

    payload = load_checkpoint(latest, map_location="cpu")
    payload["env_state"] = None
    payload["rank_states"] = []
    payload["runner"] = {"episodes": payload["runner"]["episodes"]}
    save_checkpoint(out, payload)


STUDIES = {  # results/<study>/ runs, beside the Table 1 runs they are compared with
    "std": (
        "walk4_ours_seed",
        "walk3_ours_seed",
        "walk2_ours_seed",
        "walk1_ours_seed",
        "walk1_mappo_seed",
        "walk1_ppo_seed",
    ),
    "choice": ("walk2_ours_seed", "walk2_mappo_seed", "walk1_ours_seed", "walk1_mappo_seed"),
    "walk1": ("walk1_ours_seed",),
    "solver": ("walk4_ours_seed", "walk2_ours_seed", "walk1_ours_seed"),
}


def report(results: Path) -> None:
    """Table 1 and Figure 4 over the Table 1 runs (and MPC), and one report per study (grouped by run)."""

    def run_report(roots: list[Path], out: Path, group_by: str) -> None:
        roots = [r for r in roots if r.exists()]
        if not roots:
            return
        command = [
            PYTHON,
            "-m",
            "warp_quad.report",
            "--runs",
            *map(str, roots),
            "--out",
            str(out),
            "--group-by",
            group_by,
        ]
        done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
        out.mkdir(parents=True, exist_ok=True)
        (out / "report.log").write_text(done.stdout + done.stderr)
        for figure in [*out.glob("*.svg"), *out.glob("*.png")]:  # the tables come back: every device call carries
            figure.unlink()  # the committed tree, and the campaign draws the figures from the committed CSVs
        print(f"report {out}: exit status {done.returncode}" + (f"\n{done.stderr.strip()}" if done.returncode else ""))

    run_report([results / "table1", results / "mpc"], results / "report", "method")
    run_report([results / "failure"], results / "report_extra" / "failure", "method")  # its failures.md
    for study, baselines in STUDIES.items():
        if (results / study).exists():
            compared = [d for d in sorted((results / "table1").glob("*")) if d.name.startswith(baselines)]
            run_report([results / study, *compared], results / "report_extra" / study, "run")


def pack(folder: Path, tarball: Path) -> list[Path]:
    """folder -> tarball (gzip); split into tarball.partNN of PART_BYTES when larger. Returns the files written."""
    for old in tarball.parent.glob(tarball.name + "*"):
        old.unlink()
    if not folder.exists() or not any(folder.rglob("*")):
        return []
    with tarfile.open(tarball, "w:gz") as tar:
        for child in sorted(folder.iterdir()):
            tar.add(child, arcname=child.name)
    if tarball.stat().st_size <= PART_BYTES:
        return [tarball]
    parts = []
    with open(tarball, "rb") as whole:
        for number in range(1000):
            chunk = whole.read(PART_BYTES)
            if not chunk:
                break
            part = tarball.with_name(f"{tarball.name}.part{number:02d}")
            part.write_bytes(chunk)
            parts.append(part)
    tarball.unlink()
    return parts


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="stage", required=True)
    sub.add_parser("plan")
    sub.add_parser("worker")
    status = sub.add_parser("progress")
    status.add_argument("--seconds", type=float, default=0.0)
    gather = sub.add_parser("collect")
    gather.add_argument("out")
    again = sub.add_parser("restore")
    again.add_argument("sources", nargs="+", type=Path, help="results trees of earlier leases, oldest first")
    table = sub.add_parser("campaign")
    table.add_argument("out", type=Path, help="a new directory for cells.md and the reports")
    table.add_argument("sources", nargs="+", type=Path, help="results trees of the leases, oldest first")
    table.add_argument("--num-envs", type=int, default=8192, help="the queue's worlds per run (default 8192)")
    args = parser.parse_args(argv)
    if args.stage == "plan":
        if error := run_overrides_error():
            print(f"gpu_queue.py: {error}", file=sys.stderr)
            return 2
        write_plan()
        return 0
    if args.stage == "campaign":
        return campaign(args.out, args.sources, args.num_envs)
    if not queue_path().exists():
        print(f"no queue at {queue_path()}: run the queue stage first", file=sys.stderr)
        return 2
    if args.stage == "worker":
        return worker()
    if args.stage == "progress":
        return progress(args.seconds)
    if args.stage == "restore":
        return restore(args.sources)
    return collect(Path(args.out))


if __name__ == "__main__":
    sys.exit(main())
