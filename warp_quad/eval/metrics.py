"""Evaluation metrics of the paper's Table 1 on batched trajectories.

Inputs are recorded evaluation rollouts of N worlds over T control steps, time-major:
``com_error [T, N, 3]``, ``terminated [T, N]``, ``truncated [T, N]``, optionally ``rmp_choice [T, N, 4]`` and
``leg_contact [T, N, 4]`` (1 where any part of the leg touches the ground).
Each world contributes one episode: its *first* episode, from step 0 up to and including the first step
where it is done (the environment auto-resets afterwards, and later steps belong to a new episode that
is not counted). Arrays may be numpy arrays or torch tensors (any device); results are numpy / Python
floats.

Conventions (written down because the paper does not state them):

- the step on which an episode ends counts as alive (its COM error is that of the terminal state);
- an episode whose first done is ``terminated`` fell, even if ``truncated`` is set on the same step;
- an episode with no done within T steps is *incomplete*: it is neither a success nor a fall, and
  :func:`summarize_episodes` refuses it unless ``allow_incomplete`` (an evaluator should run exactly
  ``max_episode_length`` steps so that every episode ends);
- the standard deviation across episodes is the sample standard deviation (ddof=1; 0 for one episode);
- the success-rate interval is the Wilson score interval, which stays inside [0, 1] and is not
  degenerate at 0% or 100% (unlike the normal approximation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from warp_quad.kernels.conventions import LEGS, RMP_CHOICES


def _to_numpy(value, name: str) -> np.ndarray:
    """numpy view of a numpy array / torch tensor / nested list; torch tensors are moved to the host once."""
    if hasattr(value, "detach") and hasattr(value, "cpu"):
        value = value.detach().cpu().numpy()
    array = np.asarray(value)
    if array.dtype == object:
        raise TypeError(f"{name}: expected a numeric array, got {type(value).__name__}")
    return array


def _check_flags(flags, name: str, shape: tuple[int, int] | None) -> np.ndarray:
    array = _to_numpy(flags, name)
    if array.ndim != 2:
        raise ValueError(f"{name}: expected shape [T, N], got {list(array.shape)}")
    if shape is not None and array.shape != shape:
        raise ValueError(f"{name}: expected shape {list(shape)} (like terminated), got {list(array.shape)}")
    if array.dtype != np.bool_:
        if not np.isin(array, (0, 1)).all():
            raise ValueError(f"{name}: expected booleans (0/1), got values {np.unique(array)[:8].tolist()}")
        array = array.astype(bool)
    return array


@dataclass(frozen=True)
class EpisodeOutcome:
    """Outcome of the first episode of each of N worlds."""

    length: np.ndarray  # [N] int64, steps in the episode (T if it had not ended)
    fell: np.ndarray  # [N] bool, ended by termination (a fall)
    timed_out: np.ndarray  # [N] bool, reached the time limit without falling (= success)

    @property
    def complete(self) -> np.ndarray:
        """[N] bool, the episode ended within the recorded horizon."""
        return self.fell | self.timed_out

    @property
    def num_episodes(self) -> int:
        return int(self.length.shape[0])


def first_episode_outcome(terminated, truncated) -> EpisodeOutcome:
    """Length and ending of each world's first episode from per-step done flags [T, N]."""
    terminated = _check_flags(terminated, "terminated", None)
    truncated = _check_flags(truncated, "truncated", terminated.shape)
    horizon = terminated.shape[0]
    if horizon == 0:
        raise ValueError("terminated: the trajectory has no steps (T = 0)")
    done = terminated | truncated
    ended = done.any(axis=0)
    first_done = np.where(ended, done.argmax(axis=0), horizon - 1)  # [N]
    length = np.where(ended, first_done + 1, horizon).astype(np.int64)
    columns = np.arange(terminated.shape[1])
    fell = ended & terminated[first_done, columns]
    timed_out = ended & ~fell
    return EpisodeOutcome(length=length, fell=fell, timed_out=timed_out)


def alive_mask(length, horizon: int) -> np.ndarray:
    """[T, N] bool: step t belongs to world n's first episode (t < length[n])."""
    length = _to_numpy(length, "length")
    if length.ndim != 1:
        raise ValueError(f"length: expected shape [N], got {list(length.shape)}")
    if length.size and (length.min() < 0 or length.max() > horizon):
        raise ValueError(f"length: values must lie in [0, {horizon}], got [{length.min()}, {length.max()}]")
    return np.arange(horizon)[:, None] < length[None, :]


def com_abs_deviation(com_error, alive) -> np.ndarray:
    """Per-episode mean absolute COM deviation [N, 3] (metres), over the steps where ``alive`` [T, N]."""
    com_error = _to_numpy(com_error, "com_error").astype(np.float64)
    alive = _check_flags(alive, "alive", None)
    if com_error.ndim != 3 or com_error.shape[2] != 3:
        raise ValueError(f"com_error: expected shape [T, N, 3], got {list(com_error.shape)}")
    if com_error.shape[:2] != alive.shape:
        raise ValueError(
            f"alive: expected shape {list(com_error.shape[:2])} (like com_error[..., 0]), got {list(alive.shape)}"
        )
    steps = alive.sum(axis=0)  # [N]
    if (steps == 0).any():
        raise ValueError(f"alive: episodes {np.flatnonzero(steps == 0)[:8].tolist()} have no alive step")
    counted = np.abs(com_error) * alive[:, :, None]
    bad = ~np.isfinite(counted).all(axis=(0, 2))
    if bad.any():
        raise ValueError(f"com_error: non-finite values in alive steps of episodes {np.flatnonzero(bad)[:8].tolist()}")
    return counted.sum(axis=0) / steps[:, None]


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (exactly 0 / 1 at the bounds at 0% / 100%)."""
    if trials <= 0:
        raise ValueError(f"trials: must be positive, got {trials}")
    if not 0 <= successes <= trials:
        raise ValueError(f"successes: must lie in [0, trials={trials}], got {successes}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence: must lie in (0, 1), got {confidence}")
    z = NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p = successes / trials
    z2n = z * z / trials
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z * math.sqrt(p * (1.0 - p) / trials + z2n / (4.0 * trials)) / (1.0 + z2n)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


def difference_interval(
    successes_a: int, trials_a: int, successes_b: int, trials_b: int, confidence: float = 0.95
) -> tuple[float, float]:
    """Interval for the difference of two independent proportions p_a - p_b: Newcombe's hybrid score interval
    (his method 10, Statistics in Medicine 17:873, 1998), built from each proportion's Wilson interval."""
    low_a, high_a = wilson_interval(successes_a, trials_a, confidence)  # these check the counts
    low_b, high_b = wilson_interval(successes_b, trials_b, confidence)
    p_a, p_b = successes_a / trials_a, successes_b / trials_b
    difference = p_a - p_b
    return (
        difference - math.sqrt((p_a - low_a) ** 2 + (high_b - p_b) ** 2),
        difference + math.sqrt((high_a - p_a) ** 2 + (p_b - low_b) ** 2),
    )


def rmp_choice_fractions(rmp_choice, alive, num_rmps: int = len(RMP_CHOICES)) -> np.ndarray:
    """How often each RMP was chosen, per leg [L, num_rmps], over the alive steps; rows sum to 1."""
    rmp_choice = _to_numpy(rmp_choice, "rmp_choice")
    alive = _check_flags(alive, "alive", None)
    if rmp_choice.ndim != 3 or rmp_choice.shape[:2] != alive.shape:
        raise ValueError(
            f"rmp_choice: expected shape [T, N, legs] with [T, N] = {list(alive.shape)}, got {list(rmp_choice.shape)}"
        )
    if not np.issubdtype(rmp_choice.dtype, np.integer):
        raise TypeError(f"rmp_choice: expected integer RMP indices, got dtype {rmp_choice.dtype}")
    counted = rmp_choice[alive]  # [steps, L]
    if counted.shape[0] == 0:
        raise ValueError("alive: no alive step to count RMP choices over")
    if counted.min() < 0 or counted.max() >= num_rmps:
        raise ValueError(f"rmp_choice: indices must lie in [0, {num_rmps}), got [{counted.min()}, {counted.max()}]")
    counts = np.stack([(counted == k).sum(axis=0) for k in range(num_rmps)], axis=1)  # [L, num_rmps]
    return counts / counted.shape[0]


def leg_contact_fractions(leg_contact, alive) -> np.ndarray:
    """Fraction of the alive steps [L] on which each leg touched the ground."""
    leg_contact = _to_numpy(leg_contact, "leg_contact")
    alive = _check_flags(alive, "alive", None)
    if leg_contact.ndim != 3 or leg_contact.shape[:2] != alive.shape:
        raise ValueError(
            f"leg_contact: expected shape [T, N, legs] with [T, N] = {list(alive.shape)}, got {list(leg_contact.shape)}"
        )
    counted = leg_contact[alive] > 0.5  # [steps, L]
    if counted.shape[0] == 0:
        raise ValueError("alive: no alive step to count leg contacts over")
    return counted.mean(axis=0)


def any_leg_contact_fraction(leg_contact, alive, legs) -> float:
    """Fraction of the alive steps on which at least one of the legs (indices) touched the ground."""
    leg_contact = _to_numpy(leg_contact, "leg_contact")
    alive = _check_flags(alive, "alive", None)
    legs = list(legs)
    if not legs:
        raise ValueError("legs: need at least one leg index")
    counted = leg_contact[alive][:, legs] > 0.5  # [steps, len(legs)]
    if counted.shape[0] == 0:
        raise ValueError("alive: no alive step to count leg contacts over")
    return float(counted.any(axis=1).mean())


@dataclass(frozen=True)
class EpisodeSummary:
    """Table 1 numbers of one evaluation (all lengths in control steps, distances in metres)."""

    episodes: int
    com_abs_dev_mean: tuple[float, float, float]
    com_abs_dev_std: tuple[float, float, float]
    successes: int
    falls: int
    success_rate: float
    success_ci95: tuple[float, float]
    mean_episode_length: float
    std_episode_length: float
    rmp_choice_per_leg: np.ndarray | None  # [4, num_rmps] or None (methods without an RMP choice)
    leg_contact_per_leg: np.ndarray | None = None  # [4] fraction of alive steps each leg touched the ground
    penalised_legs: tuple[str, ...] = ()  # the task's penalised legs (names in LEGS)
    penalised_contact_any: float | None = None  # fraction of alive steps with any penalised leg down; None: none
    tracking_successes: int | None = None  # successes whose mean planar COM deviation is under TRACKING_TOLERANCE_M
    tracking_ci95: tuple[float, float] | None = None
    planar_com_dev_mean: float | None = None  # mean over episodes of the per-episode mean planar deviation [m]
    thigh_contact_per_leg: np.ndarray | None = None  # [4] fraction of alive steps each thigh (or knee) touched
    thigh_contact_any: float | None = None  # fraction of alive steps with any leg's thigh down


# a success that also tracks its target: a robot that stands still while the target moves away does not count
TRACKING_TOLERANCE_M = 0.10


def planar_com_deviation(com_error, alive) -> np.ndarray:
    """Per-episode mean planar COM deviation |(x, y)| [N] (metres), over the steps where ``alive`` [T, N]."""
    com_error = _to_numpy(com_error, "com_error").astype(np.float64)
    alive = _check_flags(alive, "alive", None)
    planar = np.linalg.norm(com_error[..., :2], axis=-1)  # [T, N]
    return (planar * alive).sum(axis=0) / np.maximum(alive.sum(axis=0), 1)


def summarize_episodes(
    com_error,
    terminated,
    truncated,
    rmp_choice=None,
    *,
    leg_contact=None,
    penalised_legs=(),
    thigh_contact=None,
    allow_incomplete: bool = False,
) -> EpisodeSummary:
    """All Table 1 metrics of one batched evaluation rollout (see the module docstring for conventions)."""
    outcome = first_episode_outcome(terminated, truncated)
    if not allow_incomplete and not outcome.complete.all():
        missing = np.flatnonzero(~outcome.complete)
        raise ValueError(
            f"episodes {missing[:8].tolist()} (of {outcome.num_episodes}) did not end within "
            f"{int(outcome.length.max())} steps; record max_episode_length steps or pass "
            "allow_incomplete=True"
        )
    horizon = _to_numpy(terminated, "terminated").shape[0]
    alive = alive_mask(outcome.length, horizon)
    per_episode = com_abs_deviation(com_error, alive)  # [N, 3]
    planar = planar_com_deviation(com_error, alive)  # [N]
    tracking = int((outcome.timed_out & (planar < TRACKING_TOLERANCE_M)).sum())
    ddof = 1 if outcome.num_episodes > 1 else 0
    successes = int(outcome.timed_out.sum())
    lengths = outcome.length.astype(np.float64)
    unknown = [leg for leg in penalised_legs if leg not in LEGS]
    if unknown:
        raise ValueError(f"penalised_legs: unknown legs {unknown}; allowed: {', '.join(LEGS)}")
    contact_per_leg = None if leg_contact is None else leg_contact_fractions(leg_contact, alive)
    penalised_any = None
    if leg_contact is not None and penalised_legs:
        penalised_any = any_leg_contact_fraction(leg_contact, alive, [LEGS.index(leg) for leg in penalised_legs])
    thigh_per_leg = thigh_any = None
    if thigh_contact is not None:
        thigh_per_leg = leg_contact_fractions(thigh_contact, alive)
        thigh_any = any_leg_contact_fraction(thigh_contact, alive, range(len(LEGS)))
    return EpisodeSummary(
        episodes=outcome.num_episodes,
        com_abs_dev_mean=tuple(float(v) for v in per_episode.mean(axis=0)),
        com_abs_dev_std=tuple(float(v) for v in per_episode.std(axis=0, ddof=ddof)),
        successes=successes,
        falls=int(outcome.fell.sum()),
        success_rate=successes / outcome.num_episodes,
        success_ci95=wilson_interval(successes, outcome.num_episodes),
        mean_episode_length=float(lengths.mean()),
        std_episode_length=float(lengths.std(ddof=ddof)),
        rmp_choice_per_leg=None if rmp_choice is None else rmp_choice_fractions(rmp_choice, alive),
        leg_contact_per_leg=contact_per_leg,
        penalised_legs=tuple(penalised_legs),
        penalised_contact_any=penalised_any,
        tracking_successes=tracking,
        tracking_ci95=wilson_interval(tracking, outcome.num_episodes),
        planar_com_dev_mean=float(planar.mean()),
        thigh_contact_per_leg=thigh_per_leg,
        thigh_contact_any=thigh_any,
    )
