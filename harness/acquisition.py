"""Acquiring demonstrations under a budget (the paper's appendix D.2).

Start with ``initial`` demonstrations of each demonstrator, estimate how feasible each
demonstrator is from those alone (ours: the f-MDPs trained and scored on the initial sets;
id_feas / ral: their scores of the initial sets; the mean weight per demonstrator), spend
``budget`` further demonstrations in proportion to that estimate (``mode: feasibility``) or evenly
(``mode: uniform``, and for gail / oracle, which define no feasibility), then imitate from what was
acquired with the method's own weights computed on it (ours trains its f-MDPs again on the
acquired sets: nothing outside them is ever seen).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from algos.config import AcquisitionConfig
from algos.demonstrations import DemonstrationSet
from algos.seeds import acquisition_rng


def allocate(budget: int, scores: Mapping[str, float], capacity: Mapping[str, int]) -> dict[str, int]:
    """Split ``budget`` over demonstrators in proportion to ``scores`` (negative counts as 0; all
    zero: evenly), at most ``capacity`` each. A demonstrator whose share reaches its capacity is
    filled and the rest is split again among the others; then whole shares, then one more for the
    largest remainders (ties: the first named)."""
    names = list(scores)
    out = dict.fromkeys(names, 0)
    left = min(int(budget), sum(int(capacity[n]) for n in names))
    while left > 0:
        open_ = [n for n in names if out[n] < capacity[n]]
        total = sum(max(float(scores[n]), 0.0) for n in open_)
        share = {n: left * (max(float(scores[n]), 0.0) / total if total > 0 else 1.0 / len(open_)) for n in open_}
        full = [n for n in open_ if share[n] >= capacity[n] - out[n]]
        if full:
            for n in full:
                left -= capacity[n] - out[n]
                out[n] = int(capacity[n])
            continue
        for n in open_:
            out[n] += math.floor(share[n])
            left -= math.floor(share[n])
        by_remainder = sorted(open_, key=lambda n: (-(share[n] - math.floor(share[n])), names.index(n)))
        for n in by_remainder[:left]:  # fewer than len(open_), each with room (share < its room)
            out[n] += 1
        left = 0
    return out


def acquire(
    full: Mapping[str, DemonstrationSet],
    config: AcquisitionConfig,
    seed: int,
    estimate: Callable[[dict[str, DemonstrationSet]], dict[str, float]] | None,
) -> tuple[dict[str, DemonstrationSet], dict[str, object]]:
    """The acquired demonstration sets and a record of how they were chosen.

    ``estimate``: feasibility per demonstrator from the initial sets (None: the method has none,
    so the budget is spent evenly). The further demonstrations of a demonstrator are the next ones
    of the same permutation as its initial ones, so a larger budget extends a smaller one's set.
    """
    perm = {name: acquisition_rng(seed, k).permutation(len(ds)) for k, (name, ds) in enumerate(full.items())}
    start = {n: min(config.initial, len(ds)) for n, ds in full.items()}
    initial = {n: full[n].select(perm[n][: start[n]]) for n in full}
    if config.mode == "feasibility" and estimate is not None:
        scores = estimate(initial)
    else:
        scores = dict.fromkeys(full, 1.0)
    capacity = {n: len(full[n]) - start[n] for n in full}
    extra = allocate(config.budget, scores, capacity)
    acquired = {n: full[n].select(np.sort(perm[n][: start[n] + extra[n]])) for n in full}
    record = {
        "initial": start,
        "estimate": {n: float(v) for n, v in scores.items()},
        "acquired_extra": extra,
        "acquired_total": {n: len(ds) for n, ds in acquired.items()},
        "mode": config.mode if estimate is not None else "uniform",
    }
    return acquired, record
