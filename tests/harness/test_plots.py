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


def test_the_mean_stops_where_the_shortest_seed_stops_and_each_seed_is_drawn_to_its_own_end():
    # seed 1 evaluated at other steps and ended at half the budget (a trial resumed or cut short)
    long = TrialRecord("pointmass", "gail", 0, 2.0, curve=[(0, 0.0), (5000, 1.0), (10000, 2.0)])
    short = TrialRecord("pointmass", "gail", 1, 3.0, curve=[(0, 2.0), (2500, 2.5), (5000, 3.0)])
    fig = learning_curves([long, short])
    (ax,) = fig.axes
    mean = next(line for line in ax.get_lines() if line.get_label() == "gail, n=2")
    # the mean at both seeds' steps within their common span, never seed 1 held flat past 5000
    assert list(mean.get_xdata()) == [0, 2500, 5000]
    assert np.allclose(mean.get_ydata(), [1.0, (0.5 + 2.5) / 2, 2.0])
    ends = sorted(max(line.get_xdata()) for line in ax.get_lines() if line.get_alpha() == 0.3)
    assert ends == [5000, 10000]
    close(fig)


def test_curves_that_count_other_steps_get_their_own_panel():
    gail = curves("gail", 2, 1.0)
    dcc = [
        TrialRecord("pointmass", "dcc", s, 1.0, curve=[(0, 0.0), (300, 1.0)], params={"imitation": "dcc"})
        for s in (0, 1)
    ]
    fig = learning_curves(gail + dcc)
    assert sorted(ax.get_xlabel() for ax in fig.axes) == ["DCC gradient steps", "environment steps"]
    for ax in fig.axes:  # one method per panel, on its own steps
        labels = [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")]
        assert labels == (["dcc, n=2"] if ax.get_xlabel() == "DCC gradient steps" else ["gail, n=2"])
    close(fig)


def test_seeds_that_share_no_steps_are_drawn_alone_and_said_so():
    early = TrialRecord("pointmass", "gail", 0, 1.0, curve=[(0, 0.0), (100, 1.0)])
    late = TrialRecord("pointmass", "gail", 1, 2.0, curve=[(200, 1.5), (300, 2.0)])  # its evaluations start later
    fig = learning_curves([early, late])
    (ax,) = fig.axes
    assert [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")] == [
        "gail, n=2 (no common steps)"
    ]
    assert sorted(tuple(line.get_xdata()) for line in ax.get_lines()) == [(0, 100), (200, 300)]
    close(fig)


def test_budgets_that_count_other_steps_get_panels_of_their_own():
    from harness.plots import budget_figure

    steps = [(0, 0.0), (100, 1.0), (200, 2.0)]
    runs = [
        TrialRecord(st, m, s, 1.0, curve=[(t, y + s + (m == "ours")) for t, y in steps], params=params)
        for st, params in (("pointmass", {}), ("panda", {"imitation": "goal_vae"}))
        for m in ("ours", "gail")
        for s in (0, 1)
    ]
    fig = budget_figure(runs, "ours")
    assert sorted(ax.get_xlabel() for ax in fig.axes) == ["budget: environment steps", "budget: goal-VAE iterations"]
    close(fig)
