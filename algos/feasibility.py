"""Feasibility scores and weights of demonstrations: pure functions (PAPER.md, stage 1).

D(xi) = sum_t gamma_f^t f_dis(s_t, s^d_t) over the f-MDP policy's deterministic rollout from
s^d_0; w(xi) = exp((-D(xi) - C) / sigma) with C = -min D by default, so the most feasible
demonstration weighs exactly 1; w is copied onto each (s_t, s_{t+1}) pair of xi and normalised
over all pairs into p_w.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from algos.distances import get_metric

if TYPE_CHECKING:
    from algos.demonstrations import DemonstrationSet, Trajectory

EXPONENT_CLIP = 50.0
"""Upper clip of the weight's exponent (the paper's code), so a user-given C cannot overflow."""


def discounted_distance(
    rollout: np.ndarray,
    demo: np.ndarray,
    gamma_f: float,
    metric: str = "l2",
    mask: np.ndarray | None = None,
    unequal_lengths: str = "sum",
    full_steps: int | None = None,
) -> np.ndarray:
    """D per trajectory.

    rollout, demo: (N, T+1, d) or (T+1, d) states of the rollout and of the demonstration;
    mask: (N, T+1) true where step t exists (variable-length trajectories), default all.
    ``unequal_lengths`` says what a trajectory with fewer than ``full_steps`` transitions (one
    that ended early, e.g. a fall) gets for the steps it lacks: 'sum' nothing, D sums the steps
    present (the paper's code); 'mass' D scaled by the discount mass of steps 1..full_steps over
    that of the steps present after the first (the discounted mean distance after the start, times
    the full mass: every f-MDP rollout starts on the demonstration's own state, whose distance is
    0, so counting it would scale a short trajectory too little); 'last' each missing step counts
    the last present step's distance. Both make a short trajectory score as a
    full one whose distance continues as it was, so it cannot look more feasible only by ending.
    ``full_steps`` defaults to T. Returns (N,) (or a scalar for 2-D input).
    """
    rollout, demo = np.asarray(rollout, dtype=np.float64), np.asarray(demo, dtype=np.float64)
    if rollout.shape != demo.shape:
        raise ValueError(f"rollout {rollout.shape} and demonstration {demo.shape} differ in shape")
    if not 0 < gamma_f <= 1:
        raise ValueError(f"gamma_f must be in (0, 1], got {gamma_f}")
    if unequal_lengths not in ("sum", "mass", "last"):
        raise ValueError(f"unequal_lengths must be 'sum', 'mass' or 'last', got {unequal_lengths!r}")
    dist = get_metric(metric)(rollout, demo)  # (N, T+1)
    discount = gamma_f ** np.arange(dist.shape[-1])
    if mask is None:
        mask = np.ones(dist.shape, dtype=bool)
    mask = np.broadcast_to(np.asarray(mask, dtype=bool), dist.shape)
    dist = np.where(mask, dist, 0.0)
    d = (dist * discount).sum(axis=-1)
    if unequal_lengths == "sum":
        return d
    full = dist.shape[-1] - 1 if full_steps is None else int(full_steps)
    present = mask.sum(axis=-1)  # states present: steps 0..present-1
    # mass[k]: the discount mass of steps 1..k (the start's distance is 0 in every rollout)
    mass = np.concatenate([[0.0], np.cumsum(gamma_f ** np.arange(1, max(full, dist.shape[-1] - 1) + 1))])
    full_mass = mass[full]
    present_mass = mass[np.maximum(present, 1) - 1]
    short = present < full + 1
    if unequal_lengths == "mass":
        return np.where(short & (present_mass > 0), d * full_mass / np.maximum(present_mass, 1e-300), d)
    last = np.take_along_axis(dist, np.maximum(present, 1)[..., None] - 1, axis=-1)[..., 0]
    return np.where(short, d + last * (full_mass - present_mass), d)


def adaptive_sigma(distances: np.ndarray, middle: float = 0.8, divisor: float = 10.0, order: str = "sorted") -> float:
    """sigma = |mean(-D over a middle 80%) - max(-D)| / 10.

    ``order`` 'sorted': the middle 80% of the sorted -D, a trimmed mean that drops the 10% most
    and the 10% least feasible (this project's default); 'index': the robot code's slice, the
    trajectories from position 10% to 90% in the order given (over demonstrators concatenated in
    order, so which demonstrations it drops depends on that order, not on D). Falls back to 1.0
    when the result is 0 (every D equal: any sigma then gives the same weights).
    """
    if order not in ("sorted", "index"):
        raise ValueError(f"order must be 'sorted' or 'index', got {order!r}")
    _check_finite(distances)
    neg = -np.asarray(distances, dtype=np.float64)
    if order == "sorted":
        neg = np.sort(neg)
    n = len(neg)
    if order == "sorted":
        cut = int(round(n * (1 - middle) / 2))
        lo, hi = cut, n - cut
    else:  # the robot code's bounds, int(N / 10) to int(9 N / 10) (1e-9: 0.1 is not exact in binary)
        lo, hi = int(n * (1 - middle) / 2 + 1e-9), int(n * (1 + middle) / 2 + 1e-9)
    core = neg[lo:hi] if hi > lo else neg
    sigma = abs(core.mean() - neg.max()) / divisor
    return float(sigma) if sigma > 1e-12 else 1.0


def _check_finite(distances: np.ndarray) -> None:
    """A NaN or infinite D (a simulation that diverged) is refused here, naming how many, rather
    than turning every weight into NaN."""
    d = np.asarray(distances, dtype=np.float64)
    if d.size == 0:
        raise ValueError("no distances to weigh")
    bad = int((~np.isfinite(d)).sum())
    if bad:
        raise ValueError(f"{bad} of {d.size} distances D are NaN or infinite (a diverged f-MDP rollout?)")


def distance_weights(distances: np.ndarray, sigma: float, c: float | None = None) -> np.ndarray:
    """w = exp((-D - C) / sigma), C = -min D unless given. distances: (N,) -> (N,) in (0, e^50]."""
    d = np.asarray(distances, dtype=np.float64)
    if d.ndim != 1 or len(d) == 0:
        raise ValueError(f"distances must be a non-empty 1-D array, got shape {d.shape}")
    if not sigma > 0:
        raise ValueError(f"sigma must be > 0, got {sigma}")
    _check_finite(d)
    if c is None:
        c = -float(d.min())
    return np.exp(np.minimum((-d - c) / sigma, EXPONENT_CLIP))


def pair_probabilities(weights: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """p_w over all (s_t, s_{t+1}) pairs: weight of xi copied onto its T_i pairs, normalised.

    weights: (N,), lengths: (N,) transitions per trajectory -> (sum T_i,) summing to 1.
    """
    w = np.repeat(np.asarray(weights, dtype=np.float64), np.asarray(lengths, dtype=np.int64))
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError("weights must be finite and non-negative")
    total = w.sum()
    if not total > 0:
        raise ValueError("every demonstration has weight 0: nothing to imitate")
    return w / total


def demonstration_transitions(
    demos: Sequence[DemonstrationSet], weights: Sequence[np.ndarray]
) -> tuple[list[Trajectory], np.ndarray]:
    """Every trajectory of ``demos`` in order, one weight per trajectory in ``weights`` (one array
    per set), and p_w over all their transitions (``pair_probabilities``)."""
    trs = [tr for ds in demos for tr in ds.trajectories]
    w = np.concatenate([np.asarray(x, dtype=np.float64) for x in weights])
    if len(w) != len(trs):
        raise ValueError(f"{len(w)} weights for {len(trs)} trajectories")
    return trs, pair_probabilities(w, np.array([len(tr) for tr in trs]))


def control_position(weights: Mapping[str, np.ndarray], control: str) -> tuple[int, float]:
    """Where the positive control (the imitator's own trajectories, feasible by construction)
    lands among the demonstrators: (rank, share), the demonstrators whose mean weight exceeds the
    control's, and the share of all their demonstrations weighted above the control's median
    weight. 0 and 0.0: no demonstration looks more feasible than the imitator itself. Uses no
    feasibility label."""
    return _how_many_above(weights, control, "the control")


def _how_many_above(values: Mapping[str, np.ndarray], name: str, what: str) -> tuple[int, float]:
    """(how many of the other demonstrators' mean values exceed ``name``'s, the share of all their
    values above ``name``'s median)."""
    own = np.asarray(values[name], dtype=np.float64)
    others = [np.asarray(v, dtype=np.float64) for n, v in values.items() if n != name]
    if not others:
        raise ValueError(f"{what} needs demonstrators to be compared with")
    rank = sum(float(v.mean()) > float(own.mean()) for v in others)
    return int(rank), float(np.mean(np.concatenate(others) > np.median(own)))


def negative_position(scores: Mapping[str, np.ndarray], negative: str) -> tuple[int, float]:
    """Where a negative control (trajectories a feasibility score should find infeasible, e.g.
    ``algos.pipeline.paced_demonstrations``) lands among the demonstrators, by the score the
    weights decrease with (D, or D / E): (rank, share), the demonstrators whose mean score is above
    the negative's (harder to track than it), and the share of all their demonstrations scored above
    the negative's median. 0 and 0.0: every demonstration looks more feasible than the negative.
    Uses no feasibility label."""
    return _how_many_above(scores, negative, "the negative control")


def demonstrator_consistency(distances: Mapping[str, np.ndarray]) -> float:
    """How much of the spread of log D lies between demonstrators rather than within one: the
    one-way intraclass correlation ICC(1) of log D grouped by demonstrator (the control counts as
    one). Every demonstration of a demonstrator comes from one robot, so its feasibility is one
    value; a score whose demonstrations of one robot scatter as widely as those of different robots
    measures the demonstration, not the dynamics. 1: every demonstrator's D is one value; about 0
    or below: the grouping explains nothing. On log D, so a common scale of D (the metric, which
    coordinates f_dis compares) does not change it. ``distances`` is the score the weights decrease
    with: D, or D / E where D / E is weighed. Uses no feasibility label, only which robot each
    demonstration came from."""
    groups = [np.log(np.maximum(np.asarray(d, dtype=np.float64), 1e-12)) for d in distances.values()]
    if len(groups) < 2 or any(len(g) < 1 for g in groups):
        raise ValueError("the consistency needs at least two demonstrators with a demonstration each")
    n = np.array([len(g) for g in groups], dtype=np.float64)
    total, k = float(n.sum()), len(groups)
    if total <= k:
        raise ValueError("the consistency needs a demonstrator with more than one demonstration")
    grand = float(np.concatenate(groups).mean())
    between = float(sum(len(g) * (g.mean() - grand) ** 2 for g in groups)) / (k - 1)
    within = float(sum(((g - g.mean()) ** 2).sum() for g in groups)) / (total - k)
    n0 = (total - float((n**2).sum()) / total) / (k - 1)
    denominator = between + (n0 - 1) * within
    return float((between - within) / denominator) if denominator > 0 else 0.0


def choose_by_control(rows: Sequence[Mapping[str, Any]], candidates: Sequence[str]) -> str:
    """The label-free rule over candidate stage-1 options: the candidate whose rows (one per
    seed: ``candidate``, ``control_rank``, ``control_share_above`` and, where recorded,
    ``consistency``) give the lowest mean rank, then the lowest mean share, then the highest mean
    consistency (``demonstrator_consistency``; compared only when every candidate's rows have it);
    a tie keeps the one listed first (the paper's options). Means are compared to 12 decimals, so
    two candidates whose shares sum to the same count tie as they should, however the floating
    point of their seeds' values rounds."""
    by_label = {label: [r for r in rows if r["candidate"] == label] for label in candidates}
    for label, mine in by_label.items():
        if not mine:
            raise ValueError(f"candidate {label!r} has no rows")
    consistent = all("consistency" in r for mine in by_label.values() for r in mine)

    def mean(values: list[float]) -> float:  # to 12 decimals: equal totals tie whatever the order
        return round(float(np.mean(values)), 12)

    def key(label: str) -> tuple[float, float, float, int]:
        mine = by_label[label]
        return (
            mean([r["control_rank"] for r in mine]),
            mean([r["control_share_above"] for r in mine]),
            -mean([r["consistency"] for r in mine]) if consistent else 0.0,
            list(candidates).index(label),
        )

    return min(candidates, key=key)


def split_pooled(pooled: np.ndarray, lengths: Mapping[str, int]) -> dict[str, np.ndarray]:
    """A value per demonstration pooled over the demonstrators (concatenated in ``lengths``'
    order) split back into one array per demonstrator."""
    if len(pooled) != sum(lengths.values()):
        raise ValueError(f"{len(pooled)} pooled values for {sum(lengths.values())} demonstrations")
    bounds = np.cumsum([0, *lengths.values()])
    return {n: pooled[bounds[k] : bounds[k + 1]] for k, n in enumerate(lengths)}
