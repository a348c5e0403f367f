"""Feasibility scores and weights of demonstrations: pure functions (PAPER.md, stage 1).

D(xi) = sum_t gamma_f^t f_dis(s_t, s^d_t) over the f-MDP policy's deterministic rollout from
s^d_0; w(xi) = exp((-D(xi) - C) / sigma) with C = -min D by default, so the most feasible
demonstration weighs exactly 1; w is copied onto each (s_t, s_{t+1}) pair of xi and normalised
over all pairs into p_w.
"""

from __future__ import annotations

import numpy as np

from algos.distances import get_metric

EXPONENT_CLIP = 50.0
"""Upper clip of the weight's exponent (the paper's code), so a user-given C cannot overflow."""


def discounted_distance(
    rollout: np.ndarray,
    demo: np.ndarray,
    gamma_f: float,
    metric: str = "l2",
    mask: np.ndarray | None = None,
) -> np.ndarray:
    """D per trajectory.

    rollout, demo: (N, T+1, d) or (T+1, d) states of the rollout and of the demonstration;
    mask: (N, T+1) true where step t exists (variable-length trajectories), default all.
    Returns (N,) (or a scalar for 2-D input).
    """
    rollout, demo = np.asarray(rollout, dtype=np.float64), np.asarray(demo, dtype=np.float64)
    if rollout.shape != demo.shape:
        raise ValueError(f"rollout {rollout.shape} and demonstration {demo.shape} differ in shape")
    if not 0 < gamma_f <= 1:
        raise ValueError(f"gamma_f must be in (0, 1], got {gamma_f}")
    dist = get_metric(metric)(rollout, demo)  # (N, T+1)
    discount = gamma_f ** np.arange(dist.shape[-1])
    if mask is not None:
        dist = np.where(mask, dist, 0.0)
    return (dist * discount).sum(axis=-1)


def adaptive_sigma(distances: np.ndarray, middle: float = 0.8, divisor: float = 10.0) -> float:
    """The robot code's sigma: |mean(-D over the middle 80% of trajectories) - max(-D)| / 10.

    Falls back to 1.0 when every D is equal (any sigma then gives the same weights).
    """
    neg = np.sort(-np.asarray(distances, dtype=np.float64))
    cut = int(round(len(neg) * (1 - middle) / 2))
    core = neg[cut : len(neg) - cut] if len(neg) - 2 * cut > 0 else neg
    sigma = abs(core.mean() - neg.max()) / divisor
    return float(sigma) if sigma > 1e-12 else 1.0


def feasibility_weights(distances: np.ndarray, sigma: float, c: float | None = None) -> np.ndarray:
    """w = exp((-D - C) / sigma), C = -min D unless given. distances: (N,) -> (N,) in (0, e^50]."""
    d = np.asarray(distances, dtype=np.float64)
    if d.ndim != 1 or len(d) == 0:
        raise ValueError(f"distances must be a non-empty 1-D array, got shape {d.shape}")
    if not sigma > 0:
        raise ValueError(f"sigma must be > 0, got {sigma}")
    if c is None:
        c = -float(d.min())
    return np.exp(np.minimum((-d - c) / sigma, EXPONENT_CLIP))


def pair_probabilities(weights: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """p_w over all (s_t, s_{t+1}) pairs: weight of xi copied onto its T_i pairs, normalised.

    weights: (N,), lengths: (N,) transitions per trajectory -> (sum T_i,) summing to 1.
    """
    w = np.repeat(np.asarray(weights, dtype=np.float64), np.asarray(lengths, dtype=np.int64))
    total = w.sum()
    if not total > 0:
        raise ValueError("every demonstration has weight 0: nothing to imitate")
    return w / total
