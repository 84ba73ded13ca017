"""Metrics of an evaluation under leg failures (the failure tasks, or any policy with `task.failure_mode` set).

Per world: its first episode (as in `metrics`), the control step its failure was scheduled for and the legs that
fail (read from the env right after its reset), and the per-step records [T, N, ...] of the rollout. Reported for
all worlds and per failed leg (or leg set), each group as a dict of:

- ``episodes``, ``success_rate``: the episode reached its time limit;
- ``reached_failure``: worlds still up when their failure began (the failure step was simulated);
  ``success_after_failure``: the rate among those, so falls before the failure do not count against recovery;
- ``com_dev_before_m`` / ``com_dev_after_m``: mean |COM - target| (3-D, metres) over the WINDOW_S seconds before and
  after the failure (alive steps of the worlds that reached it);
- ``recovery_s_median`` and ``recovered_rate``: the time from the failure until the COM is within RECOVERY_RADIUS_M
  of its target and stays there for RECOVERY_HOLD_S (or to the end of an episode that timed out); a world that
  falls or never settles has not recovered (infinite time, so the median is null when fewer than half recover);
- ``failed_leg_contact_after``: fraction of the alive steps after the failure on which a failed leg touched the
  ground (the penalised contact of a `lift` failure; a limp leg's dragging for `limp`).
"""

from __future__ import annotations

import math

import numpy as np

from warp_quad.eval.metrics import first_episode_outcome
from warp_quad.kernels.conventions import LEGS

WINDOW_S = 2.0
RECOVERY_RADIUS_M = 0.05
RECOVERY_HOLD_S = 1.0
GROUP_FIELDS = (
    "episodes",
    "success_rate",
    "reached_failure",
    "success_after_failure",
    "com_dev_before_m",
    "com_dev_after_m",
    "recovery_s_median",
    "recovered_rate",
    "failed_leg_contact_after",
)


def failure_changes(task, mode: str, legs: tuple[str, ...] | None = None) -> dict:
    """The task changes that evaluate a policy of `task` (its TaskConfig) under a `mode` failure of `legs` (None: any
    leg the task does not penalise). A named leg the task penalises is no longer penalised from the start: it
    fails, so a walk3 policy meets the failure of the leg it was trained to lift. The observation stays the one the
    policy was trained with (failure_observed is not changed)."""
    changes: dict = {"failure_mode": mode}
    if legs is not None:
        changes["failure_legs"] = list(legs)
        changes["penalised_legs"] = [leg for leg in task.penalised_legs if leg not in legs]
    return changes


def leg_set_name(legs_row: np.ndarray) -> str:
    """'LF', or 'LF+RH' for two failed legs."""
    return "+".join(leg for leg, flag in zip(LEGS, legs_row) if flag > 0.5)


def failure_metrics(
    *,
    com_error,
    terminated,
    truncated,
    leg_contact,
    failure_step,
    failure_legs,
    control_dt: float,
    mode: str,
    window: tuple[float, float],
) -> dict:
    """The record's ``failure`` entry: {"mode", "window_s", "radius_m", "hold_s", "all": group, "per_leg": {...}}."""
    com_error = np.asarray(com_error, dtype=np.float64)
    failure_step = np.asarray(failure_step, dtype=np.int64)
    failure_legs = np.asarray(failure_legs) > 0.5
    horizon, n = com_error.shape[:2]
    if failure_step.shape != (n,) or failure_legs.shape != (n, len(LEGS)):
        raise ValueError(f"failure schedule: expected [N] steps and [N, 4] legs for N={n} worlds")
    outcome = first_episode_outcome(terminated, truncated)
    steps = np.arange(horizon)[:, None]
    alive = steps < outcome.length[None, :]
    after = alive & (steps >= failure_step[None, :])
    width = int(round(WINDOW_S / control_dt))
    before_window = alive & (steps < failure_step[None, :]) & (steps >= failure_step[None, :] - width)
    after_window = after & (steps < failure_step[None, :] + width)
    distance = np.linalg.norm(com_error, axis=2)  # [T, N]
    hold = int(round(RECOVERY_HOLD_S / control_dt))
    recovery = recovery_steps(distance, alive, outcome.timed_out, failure_step, hold)
    contact = np.asarray(leg_contact) > 0.5  # [T, N, 4]
    failed_down = (contact & failure_legs[None, :, :]).any(axis=2) & after
    per_world = {
        "success": outcome.timed_out,
        "reached": failure_step < outcome.length,
        "before": _window_mean(distance, before_window),
        "after": _window_mean(distance, after_window),
        "recovery": recovery,
        "failed_down": failed_down.sum(axis=0),
        "after_steps": after.sum(axis=0),
    }
    names = np.array([leg_set_name(row) for row in failure_legs])
    per_leg = {name: _group(per_world, names == name, control_dt) for name in sorted(set(names), key=_leg_order)}
    return {
        "mode": mode,
        "window_s": [float(window[0]), float(window[1])],
        "radius_m": RECOVERY_RADIUS_M,
        "hold_s": RECOVERY_HOLD_S,
        "all": _group(per_world, np.ones(n, dtype=bool), control_dt),
        "per_leg": per_leg,
    }


def recovery_steps(distance, alive, timed_out, failure_step, hold: int) -> np.ndarray:
    """[N] steps from the failure until the COM stays within the radius for `hold` steps (inf: never)."""
    horizon, n = distance.shape
    inside = alive & (distance <= RECOVERY_RADIUS_M)
    run = np.zeros((horizon + 1, n), dtype=np.int64)  # run[t]: consecutive inside steps from t on
    for t in range(horizon - 1, -1, -1):  # over steps, vectorised over worlds
        run[t] = np.where(inside[t], run[t + 1] + 1, 0)
    run = run[:horizon]
    length = alive.sum(axis=0)
    steps = np.arange(horizon)[:, None]
    to_the_end = timed_out[None, :] & (steps + run == length[None, :])  # inside until a successful end
    settled = (run >= hold) | (to_the_end & (run > 0))
    settled &= steps >= failure_step[None, :]
    first = np.where(settled.any(axis=0), settled.argmax(axis=0), -1)
    return np.where(first >= 0, first - failure_step, np.inf).astype(np.float64)


def _window_mean(values, mask) -> np.ndarray:
    counts = mask.sum(axis=0)
    sums = (values * mask).sum(axis=0)
    return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def _group(per_world: dict, members: np.ndarray, control_dt: float) -> dict:
    episodes = int(members.sum())
    reached = members & per_world["reached"]
    count = int(reached.sum())
    recovery = per_world["recovery"][reached] * control_dt
    median = float(np.median(recovery)) if count else math.nan
    after_steps = int(per_world["after_steps"][reached].sum())
    return {
        "episodes": episodes,
        "success_rate": float(per_world["success"][members].mean()) if episodes else None,
        "reached_failure": count,
        "success_after_failure": float(per_world["success"][reached].mean()) if count else None,
        "com_dev_before_m": _nanmean(per_world["before"][reached]),
        "com_dev_after_m": _nanmean(per_world["after"][reached]),
        "recovery_s_median": median if math.isfinite(median) else None,
        "recovered_rate": float(np.isfinite(recovery).mean()) if count else None,
        "failed_leg_contact_after": float(per_world["failed_down"][reached].sum() / after_steps)
        if after_steps
        else None,
    }


def _nanmean(values) -> float | None:
    values = values[np.isfinite(values)]
    return float(values.mean()) if values.size else None


def _leg_order(name: str) -> tuple:
    return tuple(LEGS.index(leg) for leg in name.split("+"))


def validate_failure(entry, where: str) -> None:
    """Check a record's optional ``failure`` entry; raise ValueError naming ``where`` and the field."""
    if not (isinstance(entry, dict) and all(isinstance(entry.get(key), dict) for key in ("all", "per_leg"))):
        raise ValueError(f"{where}: failure must hold 'all' and 'per_leg' groups, got {entry!r}")
    for name, group in [("all", entry["all"]), *((f"per_leg.{k}", v) for k, v in entry["per_leg"].items())]:
        missing = [field for field in GROUP_FIELDS if field not in group]
        if missing:
            raise ValueError(f"{where}: failure.{name} lacks {missing}")
        for field in ("success_rate", "success_after_failure", "recovered_rate", "failed_leg_contact_after"):
            value = group[field]
            if value is not None and not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
                raise ValueError(f"{where}: failure.{name}.{field} must be a fraction in [0, 1] or null, got {value!r}")


FAILURE_HEADER = (
    "| task | method | failure | failed leg | episodes | success | success after failure | COM dev. 2 s before / "
    "after [cm] | recovery median [s] (recovered) | failed-leg contact after |\n"
    "|---|---|---|---|---|---|---|---|---|---|"
)


def failure_rows(record: dict) -> list[str]:
    """Markdown rows (header FAILURE_HEADER) of one evaluation: all worlds, then each failed leg."""
    entry = record["failure"]
    rows = []
    for leg, group in [("all", entry["all"]), *entry["per_leg"].items()]:
        rows.append(
            f"| {record['task']} | {record['method']} | {entry['mode']} | {leg} | {group['episodes']} | "
            f"{_percent(group['success_rate'])} | {_percent(group['success_after_failure'])} | "
            f"{_cm(group['com_dev_before_m'])} / {_cm(group['com_dev_after_m'])} | "
            f"{_seconds(group['recovery_s_median'])} ({_percent(group['recovered_rate'])}) | "
            f"{_percent(group['failed_leg_contact_after'])} |"
        )
    return rows


def failures_markdown(records: list[dict]) -> str:
    """The report's failures.md: every evaluation under a failure, by task, method and mode (docs/FAILURES.md)."""
    order = sorted(records, key=lambda r: (r["task"], r["method"], r["failure"]["mode"], r["extra"].get("train_seed")))
    lines = [
        "# Walking on after a leg fails",
        "",
        f"Deterministic policies under a leg failure mid-episode. Success after failure: among the worlds still up "
        f"when it came. COM deviation: mean 3-D distance from the target in the {WINDOW_S:g} s before / after. "
        f"Recovery: until the COM stays within {100 * RECOVERY_RADIUS_M:g} cm of its target for {RECOVERY_HOLD_S:g} s "
        "(median over the worlds that reached the failure; never: fewer than half did).",
        "",
        FAILURE_HEADER,
    ]
    for record in order:
        lines += failure_rows(record)
    return "\n".join(lines) + "\n"


def _percent(value) -> str:
    return "—" if value is None else f"{100 * value:.1f}%"


def _cm(value) -> str:
    return "—" if value is None else f"{100 * value:.1f}"


def _seconds(value) -> str:
    return "never" if value is None else f"{value:.2f}"
