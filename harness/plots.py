"""Figures for the MLflow UI: returns per method and mean weight per demonstrator, at a glance."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from harness.analysis import TrialOutcome  # noqa: E402


def summary_figure(outcomes: Sequence[TrialOutcome]) -> Figure:
    """Left: final expected return per method (mean, std, each seed). Right: weights per demonstrator."""
    by_method: dict[str, list[TrialOutcome]] = defaultdict(list)
    for o in outcomes:
        by_method[o.method].append(o)
    methods = sorted(by_method)
    demonstrators = sorted({d for o in outcomes for d in o.mean_weights})
    fig, (ax_r, ax_w) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for i, m in enumerate(methods):
        rets = np.array([o.final_return for o in by_method[m]])
        ax_r.bar(i, rets.mean(), yerr=rets.std(ddof=1) if len(rets) > 1 else 0, capsize=6, alpha=0.6)
        ax_r.scatter(np.full(len(rets), i), rets, color="black", s=12, zorder=3)
    ax_r.set_xticks(range(len(methods)), methods)
    ax_r.set_ylabel("expected return (final)")
    ax_r.set_title("return per method (bars: mean +- std, dots: seeds)")
    width = 0.8 / max(1, len(methods))
    for i, m in enumerate(methods):
        w = [np.mean([o.mean_weights.get(d, np.nan) for o in by_method[m]]) for d in demonstrators]
        ax_w.bar(np.arange(len(demonstrators)) + i * width, w, width, label=m)
    ax_w.set_xticks(np.arange(len(demonstrators)) + width * (len(methods) - 1) / 2, demonstrators)
    ax_w.set_ylabel("mean feasibility weight")
    ax_w.set_title("weight per demonstrator")
    ax_w.legend()
    return fig
