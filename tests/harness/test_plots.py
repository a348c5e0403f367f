"""The report's learning-curve figure: each seed's curve is drawn, the t band only where it can
be read (3 or more seeds; with 2 it spans 12.7 standard errors either side)."""

from __future__ import annotations

import numpy as np
from matplotlib.collections import PolyCollection
from scipy import stats

from harness.plots import close, learning_curves
from harness.results import TrialRecord


def curves(method: str, seeds: int, level: float) -> list[TrialRecord]:
    steps = (0, 5000, 10000)
    return [
        TrialRecord("pointmass", method, seed, level + seed, curve=[(s, level + seed + s / 1e4) for s in steps])
        for seed in range(seeds)
    ]


def test_each_seed_is_drawn_and_the_band_needs_three_seeds():
    fig = learning_curves(curves("gail", 2, 1.0) + curves("oracle", 3, 5.0))
    (ax,) = fig.axes
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == 1  # the oracle's; gail's 2 seeds get none
    # the oracle's band: its 3 seeds' mean (6 at the start, 7 at the end) +- t(0.975, 2) s.e. (s.e. 1 / sqrt 3)
    half = stats.t.ppf(0.975, 2) / np.sqrt(3)
    ys = bands[0].get_paths()[0].vertices[:, 1]
    assert np.isclose(ys.min(), 6.0 - half) and np.isclose(ys.max(), 7.0 + half)
    lines = {(tuple(line.get_ydata()), line.get_alpha()) for line in ax.get_lines()}
    for level, seeds in ((1.0, 2), (5.0, 3)):
        for seed in range(seeds):  # every seed's own curve, faint
            assert ((level + seed, level + seed + 0.5, level + seed + 1.0), 0.3) in lines
    labels = [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")]
    assert labels == ["gail, n=2", "oracle, n=3"]
    # the y range follows the curves (gail 1-3, oracle 5-8), not a 2-seed band of +- 12.7 s.e.
    low, high = ax.get_ylim()
    assert -1.0 < low < 1.0 and 8.0 < high < 10.5
    close(fig)
