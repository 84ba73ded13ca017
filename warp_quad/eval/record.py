"""The evaluation JSON (schema ``warp_quad.evaluation/2``): what ``warp_quad.evaluate`` writes and
``warp_quad.report`` reads. Any method (ours, ppo, mappo, mpc, ...) that writes this record joins Table 1.

Fields (all distances in metres, lengths in control steps unless a field says otherwise)::

    schema              "warp_quad.evaluation/2" (/1 records, which lack leg_contact, are still read)
    task                task name ("walk4", "walk3", "walk2", "walk1", ...)
    method              method name ("ours", "ppo", "mappo", "mpc", ...)
    checkpoint          path of the evaluated checkpoint, or null (a controller without one)
    seed                evaluation seed (int)
    device              torch/warp device the rollout ran on ("cpu", "cuda:0")
    git_revision        `git describe --always --dirty` of the code that ran, or "unknown"
    randomization       domain randomisation on during evaluation (bool)
    control_dt          seconds per control step
    max_episode_length  time limit in control steps
    episodes            number of evaluated episodes (one per world)
    com_abs_dev         {"unit": "m", "mean": [x, y, z], "std": [x, y, z]}: per-episode mean |COM - target|
                        over the episode's steps, then mean / sample std across episodes
    success             {"count": k, "rate": k / episodes, "ci95": [low, high], "interval": "wilson"}
    falls               episodes ended by a fall
    episode_length      {"unit": "steps", "mean": m, "std": s, "mean_s": m * control_dt}
    rmp_choice          null, or {"names": ["target", "collision"], "overall": [f0, f1],
                        "per_leg": {"LF": [f0, f1], "RF": ..., "LH": ..., "RH": ...}} (fractions of alive steps)
    leg_contact         null (not recorded), or {"per_leg": {"LF": f, ...}: fraction of alive steps each leg touched
                        the ground, "penalised_legs": [...] (the task's), "penalised_any": fraction of alive steps
                        with at least one penalised leg down, null when the task penalises none}   (new in /2)
    thigh_contact       optional (absent in older records): {"per_leg": {"LF": f, ...}, "any": f}: fractions of alive
                        steps on which a leg's thigh (its lower end the knee) touched the ground, and on which any
                        leg's did: a robot kneeling or lying on a leg it may use passes as standing on it otherwise
    tracking_success    optional (absent in older records): {"count": k, "rate", "ci95", "interval": "wilson",
                        "tolerance_m": 0.10, "planar_com_dev_mean_m"}: successes whose mean planar COM deviation
                        |(x, y)| over the episode stays under tolerance_m, so a robot that survives standing still
                        while its target walks away does not count
    failure             optional, only under leg failures (warp_quad.eval.failures): {"mode", "window_s", "radius_m",
                        "hold_s", "all": group, "per_leg": {"LF": group, ...}}, each group with episodes,
                        success_rate, reached_failure, success_after_failure, com_dev_before_m / com_dev_after_m,
                        recovery_s_median, recovered_rate, failed_leg_contact_after
    created_utc         ISO 8601 time the record was written
    extra               free-form dict; evaluate writes train_seed (the report tells trained runs apart by it),
                        train_samples, batch_size, episode_seconds, episode_seconds_override, rollout_seconds,
                        control_steps, wall_s_per_control_step; the MPC adds planner (its settings) and
                        planner_cost (planning_worlds, planning_worlds_per_robot, env_steps_per_control_step)

The paper's protocol (`protocol_deviations`): at least PROTOCOL_EPISODES episodes of the task's own length, domain
randomisation on. The report marks Table 1 cells whose evaluations differ from it.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from pathlib import Path

from warp_quad.eval.failures import validate_failure
from warp_quad.eval.metrics import TRACKING_TOLERANCE_M, EpisodeSummary
from warp_quad.kernels.conventions import LEGS, RMP_CHOICES
from warp_quad.utils.provenance import git_revision

SCHEMA = "warp_quad.evaluation/2"
PROTOCOL_EPISODES = 300  # episodes of each Table 1 evaluation in the paper
SCHEMA_PREFIX = "warp_quad.evaluation/"
READABLE_SCHEMAS = ("warp_quad.evaluation/1", SCHEMA)

_REQUIRED = {
    "schema": str,
    "task": str,
    "method": str,
    "checkpoint": (str, type(None)),
    "seed": int,
    "device": str,
    "git_revision": str,
    "randomization": bool,
    "control_dt": (int, float),
    "max_episode_length": int,
    "episodes": int,
    "com_abs_dev": dict,
    "success": dict,
    "falls": int,
    "episode_length": dict,
    "rmp_choice": (dict, type(None)),
    "leg_contact": (dict, type(None)),
    "created_utc": str,
    "extra": dict,
}


def build_record(
    summary: EpisodeSummary,
    *,
    task: str,
    method: str,
    checkpoint: str | None,
    seed: int,
    device: str,
    randomization: bool,
    control_dt: float,
    max_episode_length: int,
    revision: str | None = None,
    extra: dict | None = None,
    failure: dict | None = None,
) -> dict:
    """The evaluation JSON of one rollout summary (validated before it is returned)."""
    rmp_choice = None
    if summary.rmp_choice_per_leg is not None:
        per_leg = summary.rmp_choice_per_leg
        rmp_choice = {
            "names": list(RMP_CHOICES[: per_leg.shape[1]]),
            "overall": [float(v) for v in per_leg.mean(axis=0)],
            "per_leg": {leg: [float(v) for v in per_leg[i]] for i, leg in enumerate(LEGS[: per_leg.shape[0]])},
        }
    leg_contact = None
    if summary.leg_contact_per_leg is not None:
        leg_contact = {
            "per_leg": {leg: float(v) for leg, v in zip(LEGS, summary.leg_contact_per_leg)},
            "penalised_legs": list(summary.penalised_legs),
            "penalised_any": summary.penalised_contact_any,
        }
    thigh = None
    if summary.thigh_contact_per_leg is not None:
        thigh = {
            "per_leg": {leg: float(v) for leg, v in zip(LEGS, summary.thigh_contact_per_leg)},
            "any": summary.thigh_contact_any,
        }
    record = {
        "schema": SCHEMA,
        "task": task,
        "method": method,
        "checkpoint": None if checkpoint is None else str(checkpoint),
        "seed": int(seed),
        "device": str(device),
        "git_revision": revision if revision is not None else git_revision(),
        "randomization": bool(randomization),
        "control_dt": float(control_dt),
        "max_episode_length": int(max_episode_length),
        "episodes": summary.episodes,
        "com_abs_dev": {"unit": "m", "mean": list(summary.com_abs_dev_mean), "std": list(summary.com_abs_dev_std)},
        "success": {
            "count": summary.successes,
            "rate": summary.success_rate,
            "ci95": list(summary.success_ci95),
            "interval": "wilson",
        },
        "falls": summary.falls,
        "episode_length": {
            "unit": "steps",
            "mean": summary.mean_episode_length,
            "std": summary.std_episode_length,
            "mean_s": summary.mean_episode_length * float(control_dt),
        },
        "rmp_choice": rmp_choice,
        "leg_contact": leg_contact,
        "tracking_success": None
        if summary.tracking_successes is None
        else {
            "count": summary.tracking_successes,
            "rate": summary.tracking_successes / summary.episodes,
            "ci95": list(summary.tracking_ci95),
            "interval": "wilson",
            "tolerance_m": TRACKING_TOLERANCE_M,
            "planar_com_dev_mean_m": summary.planar_com_dev_mean,
        },
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "extra": dict(extra or {}),
    }
    if thigh is not None:
        record["thigh_contact"] = thigh
    if failure is not None:
        record["failure"] = failure
    validate_record(record, "build_record")
    return record


def _vector3(value, where: str, field: str) -> list[float]:
    if not (
        isinstance(value, list)
        and len(value) == 3
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    ):
        raise ValueError(f"{where}: {field} must be a list of 3 finite numbers, got {value!r}")
    if min(value) < 0:
        raise ValueError(f"{where}: {field} must be non-negative, got {value!r}")
    return value


def validate_record(record: dict, where: str) -> dict:
    """Check an evaluation record; raise ValueError naming ``where`` and the bad field."""
    if not isinstance(record, dict):
        raise ValueError(f"{where}: expected a JSON object, got {type(record).__name__}")
    if record.get("schema") not in READABLE_SCHEMAS:
        raise ValueError(f"{where}: schema must be one of {', '.join(READABLE_SCHEMAS)}, got {record.get('schema')!r}")
    if record["schema"] != SCHEMA:
        record.setdefault("leg_contact", None)  # /1 had no contact fractions
    for field, kind in _REQUIRED.items():
        if field not in record:
            raise ValueError(f"{where}: missing field {field!r} (required: {', '.join(_REQUIRED)})")
        value = record[field]
        if isinstance(value, bool) and kind is int:
            raise ValueError(f"{where}: {field} must be an integer, got {value!r}")
        if not isinstance(value, kind):
            raise ValueError(
                f"{where}: {field} has type {type(value).__name__}, expected {getattr(kind, '__name__', kind)}"
            )
    for field in ("task", "method"):
        if not record[field]:
            raise ValueError(f"{where}: {field} must be a non-empty string")
    episodes = record["episodes"]
    if episodes <= 0:
        raise ValueError(f"{where}: episodes must be positive, got {episodes}")
    _vector3(record["com_abs_dev"].get("mean"), where, "com_abs_dev.mean")
    _vector3(record["com_abs_dev"].get("std"), where, "com_abs_dev.std")
    if record["com_abs_dev"].get("unit") != "m":
        raise ValueError(f"{where}: com_abs_dev.unit must be 'm', got {record['com_abs_dev'].get('unit')!r}")
    success = record["success"]
    count, rate, ci95 = success.get("count"), success.get("rate"), success.get("ci95")
    if not isinstance(count, int) or not 0 <= count <= episodes:
        raise ValueError(f"{where}: success.count must be an integer in [0, episodes={episodes}], got {count!r}")
    if not isinstance(rate, (int, float)) or abs(rate - count / episodes) > 1e-9:
        raise ValueError(f"{where}: success.rate must equal count / episodes = {count / episodes}, got {rate!r}")
    if not (
        isinstance(ci95, list) and len(ci95) == 2 and 0.0 <= ci95[0] <= rate + 1e-12 and rate - 1e-12 <= ci95[1] <= 1.0
    ):
        raise ValueError(f"{where}: success.ci95 must be [low, high] with 0 <= low <= rate <= high <= 1, got {ci95!r}")
    if not 0 <= record["falls"] <= episodes - count:
        raise ValueError(
            f"{where}: falls must lie in [0, episodes - successes = {episodes - count}], got {record['falls']}"
        )
    length = record["episode_length"]
    mean_length = length.get("mean")
    if not isinstance(mean_length, (int, float)) or not 0 < mean_length <= record["max_episode_length"]:
        raise ValueError(
            f"{where}: episode_length.mean must lie in (0, max_episode_length="
            f"{record['max_episode_length']}], got {mean_length!r}"
        )
    choice = record["rmp_choice"]
    if choice is not None:
        names, overall = choice.get("names"), choice.get("overall")
        if not (isinstance(names, list) and isinstance(overall, list) and len(names) == len(overall) > 0):
            raise ValueError(f"{where}: rmp_choice needs 'names' and 'overall' lists of equal length, got {choice!r}")
        if abs(sum(overall) - 1.0) > 1e-6 or min(overall) < 0:
            raise ValueError(f"{where}: rmp_choice.overall must be fractions summing to 1, got {overall!r}")
    contact = record["leg_contact"]
    if contact is not None:
        per_leg, legs, any_down = contact.get("per_leg"), contact.get("penalised_legs"), contact.get("penalised_any")
        if not (
            isinstance(per_leg, dict) and all(isinstance(v, (int, float)) and 0.0 <= v <= 1.0 for v in per_leg.values())
        ):
            raise ValueError(f"{where}: leg_contact.per_leg must map legs to fractions in [0, 1], got {per_leg!r}")
        if not (isinstance(legs, list) and all(leg in per_leg for leg in legs)):
            raise ValueError(f"{where}: leg_contact.penalised_legs must list legs of per_leg, got {legs!r}")
        if legs and not (isinstance(any_down, (int, float)) and 0.0 <= any_down <= 1.0):
            raise ValueError(f"{where}: leg_contact.penalised_any must be a fraction in [0, 1], got {any_down!r}")
    thigh = record.get("thigh_contact")
    if thigh is not None:
        per_leg = thigh.get("per_leg") or {}
        fractions = [*per_leg.values(), thigh.get("any")]
        if set(per_leg) != set(LEGS) or not all(isinstance(v, (int, float)) and 0.0 <= v <= 1.0 for v in fractions):
            raise ValueError(f"{where}: thigh_contact needs per_leg fractions of {LEGS} and any, got {thigh!r}")
    if "failure" in record:
        validate_failure(record["failure"], where)
    return record


# how an evaluation can differ from the paper's protocol: mark in Table 1, meaning
PROTOCOL_MARKS = {
    "episode_length": ("*", "episode length changed (--episode-seconds)"),
    "episodes": ("\u2020", f"fewer than {PROTOCOL_EPISODES} episodes"),
    "randomization": ("\u2021", "domain randomisation off"),
}


def protocol_deviations(record: dict, episodes: int | None = None) -> list[str]:
    """The PROTOCOL_MARKS keys in which ``record`` differs from the paper's protocol (``episodes``: a pooled count
    to judge instead of the record's own)."""
    deviations = []
    if record["extra"].get("episode_seconds_override"):
        deviations.append("episode_length")
    if (record["episodes"] if episodes is None else episodes) < PROTOCOL_EPISODES:
        deviations.append("episodes")
    if not record["randomization"]:
        deviations.append("randomization")
    return deviations


def read_record(path: str | os.PathLike) -> dict | None:
    """The evaluation record in ``path``; None for a JSON file of another kind (no evaluation schema)."""
    path = Path(path)
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not a readable JSON file ({error})") from error
    if not (isinstance(record, dict) and str(record.get("schema", "")).startswith(SCHEMA_PREFIX)):
        return None
    return validate_record(record, str(path))


DETAIL_HEADER = (
    "| task | method | train seed | eval seed | episodes | COM abs. deviation X/Y/Z [cm] (std) | "
    "success [95% CI] | mean length [s] | RMP target/collision | penalised contact (per leg) | thigh contact | "
    "rand. | checkpoint | revision |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def format_percent_ci(count: int, episodes: int, ci95) -> str:
    return f"{100 * count / episodes:.1f}% [{100 * ci95[0]:.1f}, {100 * ci95[1]:.1f}]"


def penalised_contact_text(record: dict) -> str:
    """'12.3% (LF 0.0%, RH 12.3%)': alive steps with a penalised leg down, then per penalised leg; '—' if none."""
    contact = record.get("leg_contact")
    if contact is None or not contact["penalised_legs"]:
        return "—"
    per_leg = ", ".join(f"{leg} {100 * contact['per_leg'][leg]:.1f}%" for leg in contact["penalised_legs"])
    return f"{100 * contact['penalised_any']:.1f}% ({per_leg})"


def thigh_contact_text(record: dict) -> str:
    """'31.0%': alive steps with any leg's thigh (or knee) on the ground; '—' where the record has none (older)."""
    thigh = record.get("thigh_contact")
    return "—" if thigh is None else f"{100 * thigh['any']:.1f}%"


def detail_row(record: dict) -> str:
    """One markdown row of the per-evaluation table (header: DETAIL_HEADER)."""
    mean_cm = [100 * v for v in record["com_abs_dev"]["mean"]]
    std_cm = [100 * v for v in record["com_abs_dev"]["std"]]
    dev = "/".join(f"{v:.2f}" for v in mean_cm) + " (" + "/".join(f"{v:.2f}" for v in std_cm) + ")"
    success = record["success"]
    choice = record["rmp_choice"]
    choice_text = "—" if choice is None else "/".join(f"{100 * v:.0f}%" for v in choice["overall"])
    checkpoint = record["checkpoint"] or "—"
    train_seed = record["extra"].get("train_seed")
    train_seed = "—" if train_seed is None else train_seed
    return (
        f"| {record['task']} | {record['method']} | {train_seed} | {record['seed']} | {record['episodes']} | {dev} | "
        f"{format_percent_ci(success['count'], record['episodes'], success['ci95'])} | "
        f"{record['episode_length']['mean_s']:.2f} | {choice_text} | {penalised_contact_text(record)} | "
        f"{thigh_contact_text(record)} | {'on' if record['randomization'] else 'off'} | {checkpoint} | "
        f"{record['git_revision']} |"
    )
