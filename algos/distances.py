"""Distance metrics f_dis between states (PAPER.md: L2 by default; L1 and cosine, appendix D.5)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np

Metric = Literal["l2", "l1", "cosine"]
METRICS: tuple[str, ...] = ("l2", "l1", "cosine")


def l2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance over the last axis: (..., d), (..., d) -> (...)."""
    return np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)


def l1(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Manhattan distance over the last axis."""
    return np.abs(np.asarray(a) - np.asarray(b)).sum(axis=-1)


def cosine(a: np.ndarray, b: np.ndarray, eps: float = 1e-8) -> np.ndarray:
    """1 - cosine similarity over the last axis, in [0, 2]; 0 for two zero vectors."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    sim = (a * b).sum(axis=-1) / np.maximum(na * nb, eps)
    both_zero = (na < eps) & (nb < eps)
    return np.where(both_zero, 0.0, 1.0 - np.clip(sim, -1.0, 1.0))


_BY_NAME: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "l2": l2,
    "l1": l1,
    "cosine": cosine,
}


def get_metric(name: str) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ValueError(f"unknown distance metric {name!r} (known: {', '.join(METRICS)})") from None
