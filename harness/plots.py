"""Every figure: the sweep's summary and the report's (returns, weights, learning curves, p over
the budget) from harness.results.TrialRecord, and a trial's weight histograms and f-MDP rollouts."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from scipy import stats  # noqa: E402

from harness.analysis import (  # noqa: E402
    budget_comparisons,
    common_steps,
    curve_unit,
    demonstrators_of,
    groups,
    mean_weight,
    reference_method,
)
from harness.results import TrialRecord  # noqa: E402


def close(fig: Figure) -> None:
    plt.close(fig)


def budget_figure(runs: Sequence[TrialRecord], reference: str | None = None) -> Figure:
    """Welch p of the reference method (ours, or the oracle in a power check) against each
    baseline over the budget (log scale), with the 0.05 line; filled markers where the
    reference's mean is above the baseline's. A panel per unit of the budget (``curve_unit``)
    where the comparisons count different steps."""
    reference = reference or reference_method(runs)
    comparisons = budget_comparisons(runs, reference)
    units = sorted({b.unit for b in comparisons}) or ["environment steps"]
    fig, axes = plt.subplots(1, len(units), figsize=(7 * len(units), 4), constrained_layout=True, squeeze=False)
    for ax, unit in zip(axes[0], units):
        for b in (b for b in comparisons if b.unit == unit):
            above = b.ref.mean(axis=0) > b.other.mean(axis=0)
            label = f"{b.setting}: {reference} vs {b.baseline}" + ("" if b.config == "default" else f" ({b.config})")
            (line,) = ax.plot(b.steps, b.p, label=label)
            ax.scatter(b.steps[above], b.p[above], color=line.get_color(), s=14)
            ax.scatter(b.steps[~above], b.p[~above], facecolors="none", edgecolors=line.get_color(), s=14)
        ax.axhline(0.05, color="black", linestyle="--", linewidth=1)
        ax.set_yscale("log")
        ax.set_xlabel(f"budget: {unit}")
        ax.set_ylabel("Welch p over seeds")
        ax.set_title(f"{reference} against each baseline over the budget (filled: {reference} ahead)")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    return fig


MIN_SEEDS_FOR_BAND = 3
"""Under 3 seeds the t band is too wide to read (with 2, 12.7 standard errors either side): the
seeds' own curves are drawn instead."""


def learning_curves(runs: Sequence[TrialRecord]) -> Figure:
    """Expected return against stage 2's steps per setting: the mean over seeds of each method
    and config, each seed's curve faint behind it, and with 3 or more seeds a 95% t confidence band.
    The mean and band interpolate the seeds' curves onto ``common_steps``; a setting whose trials'
    curves count different steps (``curve_unit``: DCC's gradient steps beside GAIfO's environment
    steps) gets a panel per unit."""
    drawn = {(r.setting, curve_unit(r)) for r in runs if r.curve}
    panels = sorted(drawn | {(r.setting, "environment steps") for r in runs if r.setting not in {s for s, _ in drawn}})
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4), constrained_layout=True, squeeze=False)
    for ax, (setting, unit) in zip(axes[0], panels):
        for (s, config, method), group in groups(runs).items():
            rs = [r for r in group if r.curve and curve_unit(r) == unit]
            if s != setting or not rs:
                continue
            steps = common_steps([r.curve for r in rs])
            if not len(steps):  # no span that every seed covers: their own curves alone
                (first,) = ax.plot(*zip(*rs[0].curve), label=f"{_label(config, method)}, n={len(rs)} (no common steps)")
                for r in rs[1:]:
                    ax.plot(*zip(*r.curve), color=first.get_color())
                continue
            ys = np.array([np.interp(steps, [p[0] for p in r.curve], [p[1] for p in r.curve]) for r in rs])
            mean = ys.mean(axis=0)
            (line,) = ax.plot(steps, mean, label=f"{_label(config, method)}, n={len(ys)}")
            if len(rs) > 1:
                for r in rs:
                    ax.plot(*zip(*r.curve), color=line.get_color(), alpha=0.3, linewidth=0.7)
            if len(ys) >= MIN_SEEDS_FOR_BAND:
                half = stats.t.ppf(0.975, len(ys) - 1) * ys.std(axis=0, ddof=1) / np.sqrt(len(ys))
                ax.fill_between(steps, mean - half, mean + half, color=line.get_color(), alpha=0.2)
        ax.set_title(f"{setting}: learning curves\n(faint: each seed; band: 95% CI over 3+ seeds)", fontsize=10)
        ax.set_xlabel(unit)
        ax.set_ylabel("expected return (deterministic episodes)")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        else:
            ax.set_title(f"{setting}: no learning curve recorded", fontsize=10)
    return fig


def discriminator_figure(runs: Sequence[TrialRecord]) -> Figure:
    """Stage 2's discriminator beside the return, per setting (a row) and trial (a colour), for
    the trials that logged its diagnostics: the return; the accuracy; P(generator) on the
    generator's batches (solid: the rollout on-policy, the replay buffer's sample off-policy), on
    the iteration's own pairs (dotted, off-policy) and on the expert pairs (dashed); the reward of
    each the same way. A generator that falls while the discriminator's statistics stay put shows
    a discriminator that no longer sees it. At least one trial must have logged them."""
    traced = [r for r in runs if r.training]
    if not traced:
        raise ValueError("no trial logged the discriminator's diagnostics")
    settings = sorted({r.setting for r in traced})
    fig, axes = plt.subplots(
        len(settings), 4, figsize=(20, 3.6 * len(settings)), constrained_layout=True, squeeze=False
    )
    sides = (  # P(generator) and reward on each side, and its line style
        ("disc_p_generator_on_generator", "reward_generator", "-"),
        ("disc_p_generator_on_recent", "reward_recent", ":"),
        ("disc_p_generator_on_expert", "reward_expert", "--"),
    )
    for row, setting in zip(axes, settings):
        for k, r in enumerate(t for t in traced if t.setting == setting):
            color = f"C{k % 10}"
            label = f"{_label(r.config, r.method)} seed {r.seed}"
            row[0].plot([p[0] for p in r.curve], [p[1] for p in r.curve], color=color, label=label)
            if "disc_accuracy" in r.training:
                acc = r.training["disc_accuracy"]
                row[1].plot([p[0] for p in acc], [p[1] for p in acc], color=color)
            for p_name, reward_name, style in sides:
                for ax, name in ((row[2], p_name), (row[3], reward_name)):
                    series = r.training.get(name)
                    if series:
                        ax.plot([p[0] for p in series], [p[1] for p in series], color=color, linestyle=style)
        key = "\n(solid: generator's batch, dotted: own recent pairs, dashed: experts')"
        titles = ("expected return", "discriminator accuracy", "P(generator)" + key, "reward" + key)
        for ax, title in zip(row, titles):
            ax.set_title(f"{setting}: {title}", fontsize=9)
            ax.set_xlabel("environment steps")
            ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
        row[0].legend(fontsize=7)
    return fig


def _label(config: str, method: str) -> str:
    return method if config == "default" else f"{method} ({config})"


def draw_returns(ax: Any, records: Sequence[TrialRecord]) -> None:
    """Final return per (setting, config, method): bars mean +- std, dots the seeds."""
    by_key = groups(records)
    keys = list(by_key)
    for i, k in enumerate(keys):
        x = np.array([r.final_return for r in by_key[k]])
        ax.bar(i, x.mean(), yerr=x.std(ddof=1) if len(x) > 1 else 0, capsize=5, alpha=0.6)
        ax.scatter(np.full(len(x), i), x, color="black", s=12, zorder=3)
    ax.set_xticks(range(len(keys)), [m if c == "default" else f"{m}\n{c}" for _, c, m in keys], fontsize=8)
    ax.set_ylabel("final expected return")
    ax.set_title("return per method (bars: mean +- std; dots: seeds)")


def draw_weights(ax: Any, records: Sequence[TrialRecord]) -> None:
    """Mean weight per demonstrator, one bar per (setting, config, method) that recorded weights."""
    by_key = {k: v for k, v in groups(records).items() if any(r.mean_weights for r in v)}
    demonstrators = demonstrators_of(records)
    width = 0.8 / max(1, len(by_key))
    for i, ((_, c, m), rs) in enumerate(by_key.items()):
        w = [mean_weight(rs, d) for d in demonstrators]
        ax.bar(np.arange(len(demonstrators)) + i * width, w, width, label=_label(c, m))
    ax.set_xticks(np.arange(len(demonstrators)) + width * (len(by_key) - 1) / 2, demonstrators)
    ax.set_ylabel("mean weight")
    ax.set_title("weight per demonstrator" if by_key else "weight per demonstrator (none recorded)")
    if by_key:
        ax.legend(fontsize=8)


def returns_figure(records: Sequence[TrialRecord]) -> Figure:
    fig, ax = plt.subplots(figsize=(max(5, 1.2 * len(groups(records))), 4), constrained_layout=True)
    draw_returns(ax, records)
    return fig


def weights_figure(records: Sequence[TrialRecord]) -> Figure:
    fig, ax = plt.subplots(figsize=(max(5, 1.5 * len(demonstrators_of(records))), 4), constrained_layout=True)
    draw_weights(ax, records)
    return fig


def summary_figure(records: Sequence[TrialRecord]) -> Figure:
    """The sweep's analysis run, at a glance: returns (left) and weights per demonstrator (right)."""
    fig, (ax_r, ax_w) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    draw_returns(ax_r, records)
    draw_weights(ax_w, records)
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


def power_check_figure(body: dict[str, Any], names: dict[str, str]) -> Figure:
    """The power check at a glance (``benchmarks/power_check.py``'s analysed table): one panel per
    setting, one column per row of the plan (a backbone at a budget); each seed's final return of
    the oracle (filled) and of gail (hollow) as a share of the setting's ceiling, each method's
    mean as a short bar, the 70% line, and the cell's Welch p under its column."""
    rows = body["rows"]
    settings = list(names)
    fig, axes = plt.subplots(
        1, len(settings), figsize=(3.2 * len(settings), 4.6), constrained_layout=True, sharey=True, squeeze=False
    )
    labels = [r["label"] for r in rows]
    top = 100.0
    for ax, setting in zip(axes[0], settings):
        for i, row in enumerate(rows):
            c = row["cells"][setting]
            if c["status"] == "not run":
                ax.text(i, 5, "no file" if c.get("elsewhere") else "not run", ha="center", fontsize=7, rotation=90)
                continue
            for method, dx, color, face in (
                ("oracle", -0.15, "tab:blue", "tab:blue"),
                ("gail", 0.15, "tab:orange", "none"),
            ):
                y = 100 * np.array(list(c[method].values()), dtype=float) / c["ceiling"]
                if not len(y):
                    continue
                top = max(top, float(y.max()))
                ax.scatter(np.full(len(y), i + dx), y, s=18, facecolors=face, edgecolors=color, zorder=3)
                ax.plot([i + dx - 0.12, i + dx + 0.12], [y.mean()] * 2, color=color, linewidth=2.5)
            p = "p\nn/a" if c["p"] is None else f"p\n{c['p']:.2g}"
            ax.text(i, -16, p, ha="center", fontsize=6.5, linespacing=1.0)
        ax.axhline(100 * body["rule"]["share"], color="black", linestyle="--", linewidth=1)
        ceilings = {f"{row['cells'][setting]['ceiling']:.4g}" for row in rows if row["cells"][setting].get("ceiling")}
        ax.set_title(f"{names[setting]} (ceiling {' / '.join(sorted(ceilings)) or '-'})", fontsize=9)
        ax.set_xticks(range(len(rows)), labels, rotation=60, ha="right", fontsize=7)
        ax.set_xlim(-0.6, len(rows) - 0.4)
    axes[0][0].set_ylim(-20, top + 8)
    axes[0][0].set_ylabel("final return, % of the ceiling\n(filled: oracle, hollow: gail; bars: means)")
    fig.suptitle(
        "The power check: each seed's final return, the oracle against gail (dashed: the 70% bar)", fontsize=10
    )
    return fig
