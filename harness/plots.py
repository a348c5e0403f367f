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


def weight_histograms(weights: dict[str, Sequence[float]], feasible: dict[str, bool] | None = None) -> Figure:
    """One histogram of log10 w per demonstrator (w in [0, 1]; the most feasible trajectory has 1;
    weights below 1e-12, zero included, are counted in the leftmost bin)."""
    names = list(weights)
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3), sharey=True, constrained_layout=True)
    axes = np.atleast_1d(axes)
    all_w = np.concatenate([np.asarray(weights[n], dtype=float) for n in names])
    top = max(0.0, float(np.log10(max(all_w.max(), 1e-12))))
    floor = float(np.log10(np.clip(all_w, 1e-12, None)).min())
    bins = np.linspace(min(floor, top - 1.0), top, 31)
    for ax, n in zip(axes, names):
        w = np.log10(np.clip(np.asarray(weights[n], dtype=float), 1e-12, None))
        label = "" if feasible is None else (" (matching)" if feasible.get(n) else " (other)")
        ax.hist(w, bins=bins, color="tab:green" if feasible and feasible.get(n) else "tab:gray")
        ax.set_title(f"{n}{label}\nmean w = {np.mean(weights[n]):.3g}", fontsize=9)
        ax.set_xlabel("log10 weight")
    axes[0].set_ylabel("demonstrations")
    return fig


def fmdp_rollout(
    name: str, rollout: Sequence[Sequence[float]], demo: Sequence[Sequence[float]], dims: int = 4
) -> Figure:
    """The f-MDP policy's rollout (dashed) against its demonstration (solid), the ``dims``
    observation dimensions that vary most in the demonstration, over the scored horizon."""
    r, d = np.asarray(rollout, dtype=float), np.asarray(demo, dtype=float)
    pick = np.argsort(-d.std(axis=0), kind="stable")[: min(dims, d.shape[1])]
    fig, axes = plt.subplots(len(pick), 1, figsize=(7, 1.6 * len(pick) + 0.6), sharex=True, constrained_layout=True)
    axes = np.atleast_1d(axes)
    for ax, j in zip(axes, pick):
        ax.plot(d[:, j], color="black", label="demonstration")
        ax.plot(r[:, j], "--", color="tab:blue", label="f-MDP rollout (imitator)")
        ax.set_ylabel(f"obs[{j}]")
    axes[0].legend(fontsize=8, loc="best")
    axes[0].set_title(f"{name}: f-MDP rollout vs its demonstration")
    axes[-1].set_xlabel("step t")
    return fig
