"""The sweep's analysis: mean +- std per method over seeds, Welch p-values (Holm-corrected), IQM
with stratified bootstrap CIs and the probability of improvement (Agarwal et al. 2021, the rliable
definitions, computed here with numpy and scipy), mean weights per demonstrator."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class TrialOutcome:
    method: str
    seed: int
    final_return: float
    mean_weights: dict[str, float]
    setting: str = ""
    config: str = "default"
    """What else varies in the sweep besides method and seed (config_label), e.g. ``weights.sigma=5``."""


GROUP_IGNORED = ("setting", "method", "seed")


def config_labels(configs: Sequence[dict[str, Any]]) -> list[str]:
    """One label per (flattened) trial config: the keys that vary across ``configs`` other than
    setting, method and seed, as ``k=v, k=v`` (sorted), or ``default`` when none vary. A key that
    varies only from one method to another (the stage-1 options ``ours-tuned`` brings) belongs to
    the method and labels nothing, so those methods stay comparable within one config."""

    def varies(k: str, group: Sequence[dict[str, Any]]) -> bool:
        return len({str(c.get(k)) for c in group}) > 1

    by_method: dict[Any, list[dict[str, Any]]] = {}
    for c in configs:
        by_method.setdefault(c.get("method"), []).append(c)
    keys = sorted(
        k
        for k in {k for c in configs for k in c}
        if k not in GROUP_IGNORED and varies(k, configs) and any(varies(k, g) for g in by_method.values())
    )
    return [", ".join(f"{k}={c.get(k)}" for k in keys) or "default" for c in configs]


def metric_safe(label: str) -> str:
    """A config label as an MLflow metric-name part (alphanumerics, _ - . space : /)."""
    return label.replace("=", ":").replace(", ", " ")


def welch_p_value(a: Sequence[float], b: Sequence[float]) -> float:
    """Two-sided Welch's t-test p-value (unequal variances); nan with fewer than 2 per side."""
    if len(a) < 2 or len(b) < 2:
        return float("nan")
    return float(stats.ttest_ind(np.asarray(a), np.asarray(b), equal_var=False).pvalue)


def holm(p_values: dict[str, float]) -> dict[str, float]:
    """Holm-Bonferroni adjusted p-values (step-down, monotone, capped at 1); nan stays nan."""
    finite = sorted((v, k) for k, v in p_values.items() if np.isfinite(v))
    m = len(finite)
    out = {k: float("nan") for k in p_values}
    running = 0.0
    for i, (v, k) in enumerate(finite):
        running = max(running, min(1.0, (m - i) * v))
        out[k] = running
    return out


def iqm(x: Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50% (scipy's trim_mean with 25% cut each side)."""
    return float(stats.trim_mean(np.asarray(x, dtype=np.float64), 0.25))


def stratified_bootstrap_ci(
    groups: Sequence[Sequence[float]], statistic=iqm, reps: int = 2000, seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """Percentile CI of ``statistic`` over the pooled runs, resampling runs within each group
    (a group: one setting's seeds) with replacement, as rliable's stratified bootstrap."""
    rng = np.random.default_rng(seed)
    arrays = [np.asarray(g, dtype=np.float64) for g in groups]
    vals = np.empty(reps)
    for r in range(reps):
        vals[r] = statistic(np.concatenate([a[rng.integers(len(a), size=len(a))] for a in arrays]))
    lo, hi = np.quantile(vals, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def probability_of_improvement(x: Sequence[float], y: Sequence[float]) -> float:
    """P(X > Y) + P(X = Y) / 2 for one run of each: the Mann-Whitney U of x over y, / (n m)."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    greater = (x[:, None] > y[None, :]).sum() + 0.5 * (x[:, None] == y[None, :]).sum()
    return float(greater / (len(x) * len(y)))


def summarise(outcomes: Sequence[TrialOutcome], reference: str = "ours") -> tuple[dict[str, float], str]:
    """Metrics for the parent run and markdown tables of returns and weights per method, one per
    setting and config. With a single group the metrics are ``summary/<method>/...`` and
    ``stats/.../<reference>_vs_<method>``; with several, ``<setting>/<config>/`` comes after
    ``summary/`` and ``stats/<kind>/``. Holm's correction runs within each group."""
    groups: dict[tuple[str, str], list[TrialOutcome]] = defaultdict(list)
    for o in outcomes:
        groups[(o.setting, o.config)].append(o)
    if len(groups) <= 1:
        return _summarise_group(outcomes, "", reference)
    metrics: dict[str, float] = {}
    parts = []
    for (setting, config), group in sorted(groups.items()):
        m, table = _summarise_group(group, f"{setting}/{metric_safe(config)}/", reference)
        metrics.update(m)
        parts.append(f"{setting}, {config}:\n\n{table}")
    return metrics, "\n\n".join(parts)


def _summarise_group(outcomes: Sequence[TrialOutcome], group: str, reference: str) -> tuple[dict[str, float], str]:
    by_method: dict[str, list[TrialOutcome]] = defaultdict(list)
    for o in outcomes:
        by_method[o.method].append(o)
    demonstrators = sorted({d for o in outcomes for d in o.mean_weights})
    metrics: dict[str, float] = {}
    header = ["method", "seeds", "expected return (mean +- std)", *(f"w({d})" for d in demonstrators)]
    rows = []
    for method in sorted(by_method):
        rets = [o.final_return for o in by_method[method]]
        mean, std = float(np.mean(rets)), float(np.std(rets, ddof=1)) if len(rets) > 1 else 0.0
        metrics[f"summary/{group}{method}/return_mean"] = mean
        metrics[f"summary/{group}{method}/return_std"] = std
        cells = [method, str(len(rets)), f"{mean:.2f} +- {std:.2f}"]
        for d in demonstrators:
            w = float(np.mean([o.mean_weights.get(d, np.nan) for o in by_method[method]]))
            metrics[f"summary/{group}{method}/mean_weight/{d}"] = w
            cells.append(f"{w:.3f}")
        rows.append(cells)
    for method, row in zip(sorted(by_method), rows):
        rets = [o.final_return for o in by_method[method]]
        metrics[f"summary/{group}{method}/return_iqm"] = iqm(rets)
        if len(rets) > 1:
            lo, hi = stratified_bootstrap_ci([rets])
            metrics[f"summary/{group}{method}/return_iqm_ci_low"] = lo
            metrics[f"summary/{group}{method}/return_iqm_ci_high"] = hi
            row.append(f"{iqm(rets):.2f} [{lo:.2f}, {hi:.2f}]")
        else:
            row.append(f"{iqm(rets):.2f}")
    header.append("IQM [95% bootstrap CI]")
    notes = []
    if reference in by_method:
        ref = [o.final_return for o in by_method[reference]]
        raw = {}
        for method in sorted(by_method):
            if method != reference:
                other = [o.final_return for o in by_method[method]]
                raw[method] = welch_p_value(ref, other)
                metrics[f"stats/p_value/{group}{reference}_vs_{method}"] = raw[method]
                pi = probability_of_improvement(ref, other) if min(len(ref), len(other)) > 1 else float("nan")
                metrics[f"stats/prob_improvement/{group}{reference}_vs_{method}"] = pi
        for method, adj in holm(raw).items():
            metrics[f"stats/p_value_holm/{group}{reference}_vs_{method}"] = adj
            notes.append(
                f"{reference} vs {method}: Welch p = {raw[method]:.3g}, Holm-corrected {adj:.3g} "
                f"({len(raw)} comparisons), P({reference} > {method}) = "
                f"{metrics[f'stats/prob_improvement/{group}{reference}_vs_{method}']:.2f}"
            )
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    if notes:
        lines.append("")
        lines += notes
    return metrics, "\n".join(lines)


def outcome_from_result(config: dict[str, Any], metrics: dict[str, Any], label: str = "default") -> TrialOutcome:
    weights = {
        k.split("/")[1]: float(v)
        for k, v in metrics.items()
        if k.startswith("feasibility/") and k.endswith("/mean_weight")
    }
    trial = config["trial"]
    return TrialOutcome(
        trial["method"], int(trial["seed"]), float(metrics["eval/final_return"]), weights, trial["setting"], label
    )
