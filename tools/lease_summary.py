"""The tables of a lease's README, read from the lease's files: what each run trained and how it evaluates, the
evaluations without a training run (the MPC planner, a policy under a failure), the CPU re-checks and the benches.

    python tools/lease_summary.py results/gpu_h200_2026-12-25f

A run is a folder with `metrics.csv` and `eval/final_seed0.json`; an evaluation only is an `eval/final_seed0.json`
without a `metrics.csv` beside its folder; the CPU re-checks are the evaluation records under `cpu_check/`; the
benches `bench/train.json`, the learner sweep's `bench/train_sweep_*.json` and `bench/env.json`. The training
columns are `metrics.csv`'s last iteration, its first iteration at a training success of 0.95, its median
samples/s and the sum of its fault counters. Numbers are printed as the READMEs write them, so that none is typed
by hand.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
from pathlib import Path

FAULTS = ("diverged_resets", "nonfinite_actions", "contact_overflows")
EVALUATION_HEADER = (
    "success [95 % Wilson] | tracking | COM dev. X/Y/Z [cm] | penalised contact (per leg) | thigh contact | mean length"
)


def rule(header: str) -> str:
    """The markdown separator row under a header row."""
    return "|---" * (header.count("|") - 1) + "|"


def section(title: str, header: str, lines: list[str]) -> list[str]:
    """A titled markdown table, or nothing when it has no rows."""
    return [f"## {title}", "", header, rule(header), *lines, ""] if lines else []


def percent(rate: float) -> str:
    return f"{100 * rate:.1f} %"


def evaluation_cells(record: dict) -> str:
    """The evaluation columns every table shares, from one evaluation JSON."""
    success = record["success"]
    low, high = success["ci95"]
    cells = [f"{percent(success['rate'])} [{100 * low:.1f}, {100 * high:.1f}]"]
    cells.append(percent(record["tracking_success"]["rate"]) if "tracking_success" in record else "—")
    cells.append(" / ".join(f"{100 * v:.2f}" for v in record["com_abs_dev"]["mean"]))
    contact = record.get("leg_contact", {})
    legs = contact.get("penalised_legs") or []
    if legs:
        per_leg = ", ".join(f"{leg} {100 * contact['per_leg'][leg]:.1f}" for leg in legs)
        cells.append(f"{percent(contact['penalised_any'])} ({per_leg})")
    else:
        cells.append("—")
    thigh = record.get("thigh_contact")
    cells.append(percent(thigh["any"]) if thigh else "—")
    cells.append(f"{record['episode_length']['mean_s']:.1f} s")
    return " | ".join(cells)


def training_cells(metrics: Path) -> tuple[str, str]:
    """(samples, training columns) from a run's metrics.csv."""
    rows = list(csv.DictReader(metrics.open()))
    if not rows:
        raise ValueError(f"{metrics}: no iterations")
    last = rows[-1]
    first = next((row for row in rows if float(row["success_fraction"]) >= 0.95), None)
    first_at = f"{float(first['samples']) / 1e6:.1f}M" if first else "never"
    std = " / ".join(f"{float(last[key]):.3f}" if last.get(key) else "—" for key in ("action_std", "action_noise"))
    speed = statistics.median(float(row["samples_per_s"]) for row in rows)
    faults = sum(int(float(row.get(name) or 0)) for row in rows for name in FAULTS)
    cells = [
        f"{float(last['success_fraction']):.2f} / {first_at}",
        std,
        f"{float(last['samples_per_s']):,.0f} / {speed:,.0f}",
        str(faults),
    ]
    return f"{float(last['samples']) / 1e6:.1f}M", " | ".join(cells)


def runs_table(lease: Path) -> list[str]:
    lines = []
    for metrics in sorted(lease.rglob("metrics.csv")):
        record_path = metrics.parent / "eval" / "final_seed0.json"
        if not record_path.exists():
            continue
        samples, training = training_cells(metrics)
        record = json.loads(record_path.read_text())
        name = metrics.parent.relative_to(lease)
        lines.append(f"| `{name}` | {samples} | {evaluation_cells(record)} | {training} |")
    header = (
        f"| run | samples | {EVALUATION_HEADER} | training success (last / 0.95 first at) | action std / noise, last |"
        " samples/s (last / median) | faults |"
    )
    return section("Training runs (300-episode evaluation, seed 0)", header, lines)


def evaluation_only_table(lease: Path) -> list[str]:
    lines = []
    for record_path in sorted(lease.rglob("eval/final_seed0.json")):
        run = record_path.parent.parent
        if (run / "metrics.csv").exists():
            continue
        record = json.loads(record_path.read_text())
        extra = record.get("extra", {})
        cost = extra.get("planner_cost", {}).get("env_steps_per_control_step")
        wall = extra.get("wall_s_per_control_step")
        planner = f"{cost:,.0f} / {wall:.3f}" if cost is not None and wall is not None else "—"
        policy = f"{record['task']} / {record['method']}"
        lines.append(
            f"| `{run.relative_to(lease)}` | {policy} | {record['episodes']} | {evaluation_cells(record)} | {planner} |"
        )
    header = (
        f"| evaluation | task / policy | episodes | {EVALUATION_HEADER} |"
        " planning env-steps / wall s per control step |"
    )
    return section("Evaluations without a training run", header, lines)


def cpu_check_table(lease: Path) -> list[str]:
    lines = []
    folder = lease / "cpu_check"
    for path in sorted(folder.rglob("*.json")):
        record = json.loads(path.read_text())
        if not str(record.get("schema", "")).startswith("warp_quad.evaluation"):
            continue  # a solver study's or a sim-to-sim summary: their own tables in the README
        seconds = record.get("extra", {}).get("rollout_seconds")
        rollout = f"{seconds:.0f} s" if seconds is not None else "—"
        name = path.relative_to(folder).as_posix()
        lines.append(f"| `{name}` | {record['episodes']} | {record['seed']} | {evaluation_cells(record)} | {rollout} |")
    header = f"| file | episodes | evaluation seed | {EVALUATION_HEADER} | rollout |"
    return section("Re-evaluated (`cpu_check/`)", header, lines)


def learner_share(result: dict) -> float:
    """(policy + bookkeeping + update) over one control step's whole device timeline."""
    rollout = result["rollout_ms_per_control_step"]
    update = result["update_ms_per_control_step"]
    return (rollout["policy"] + rollout["bookkeeping"] + update) / (sum(rollout.values()) + update)


def bench_tables(lease: Path) -> list[str]:
    lines = []
    train = lease / "bench" / "train.json"
    # the lease-start bench, then the learner sweep's (its base is a copy of train.json where the sizes agree)
    trains = [train, *sorted((lease / "bench").glob("train_sweep_[0-9]*.json"))] if train.exists() else []
    if trains:
        bench = json.loads(train.read_text())
        lines += [f"## bench train ({bench.get('device_name', bench['device'])})", ""]
        header = (
            "| worlds | method | learner | training samples/s | policy | env | bookkeeping | other | update |"
            " learner share | peak CUDA memory |"
        )
        lines += [header, rule(header)]
    for path in trains:
        bench = json.loads(path.read_text())
        learner = " ".join(f"`{item}`" for item in bench.get("overrides", [])) or "defaults"
        for r in bench["results"]:
            peak = r.get("peak_cuda_bytes")
            cells = [f"{r['num_envs']:,}", r["method"], learner, f"{r['samples_per_s']:,.0f}"]
            if "rollout_ms_per_control_step" in r:  # the device timeline, in the benches since 2026-12-23
                ms = r["rollout_ms_per_control_step"]
                cells += [f"{ms[phase]:.2f}" for phase in ("policy", "env", "bookkeeping", "other")]
                cells += [f"{r['update_ms_per_control_step']:.2f}", percent(learner_share(r))]
            else:
                cells += ["—"] * 6
            cells.append(f"{peak / 1e9:.2f} GB" if peak else "—")
            lines.append("| " + " | ".join(cells) + " |")
    if trains:
        lines.append("")
    env = lease / "bench" / "env.json"
    if env.exists():
        bench = json.loads(env.read_text())
        lines += [f"## bench env ({bench.get('device_name', bench['device'])})", ""]
        modes = [m for m in bench["results"][0] if m != "num_envs"]
        header = "| worlds | " + " | ".join(f"{m} env-steps/s (x bare cost)" for m in modes) + " | KiB per world |"
        lines += [header, rule(header)]
        for r in bench["results"]:
            cells = []
            for mode in modes:
                ratio = r[mode].get("overhead_vs_bare")
                cells.append(f"{r[mode]['env_steps_per_s']:,.0f}" + (f" ({ratio:.2f}x)" if ratio else ""))
            per_world = " / ".join(f"{r[m]['memory']['bytes_per_world'] / 1024:.0f}" for m in modes)
            lines.append(f"| {r['num_envs']:,} | " + " | ".join(cells) + f" | {per_world} |")
        lines.append("")
    return lines


def summary(lease: Path) -> str:
    sections = runs_table(lease) + evaluation_only_table(lease) + cpu_check_table(lease) + bench_tables(lease)
    return "\n".join(sections)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("lease", type=Path, help="a lease's folder, results/gpu_<card>_<date>")
    args = parser.parse_args(argv)
    if not args.lease.is_dir():
        print(f"lease_summary.py: {args.lease} is not a folder", file=sys.stderr)
        return 2
    text = summary(args.lease)
    if not text:
        print(f"lease_summary.py: {args.lease} has no runs, evaluations, CPU checks or benches", file=sys.stderr)
        return 2
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
