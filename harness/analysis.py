"""The sweep's analysis: mean +- std per method over seeds, Welch p-values, mean weights per demonstrator."""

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


def welch_p_value(a: Sequence[float], b: Sequence[float]) -> float:
    """Two-sided Welch's t-test p-value (unequal variances); nan with fewer than 2 per side."""
    if len(a) < 2 or len(b) < 2:
        return float("nan")
    return float(stats.ttest_ind(np.asarray(a), np.asarray(b), equal_var=False).pvalue)


def summarise(outcomes: Sequence[TrialOutcome], reference: str = "ours") -> tuple[dict[str, float], str]:
    """Metrics for the parent run and a markdown table of returns and weights per method."""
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
        metrics[f"summary/{method}/return_mean"] = mean
        metrics[f"summary/{method}/return_std"] = std
        cells = [method, str(len(rets)), f"{mean:.2f} +- {std:.2f}"]
        for d in demonstrators:
            w = float(np.mean([o.mean_weights.get(d, np.nan) for o in by_method[method]]))
            metrics[f"summary/{method}/mean_weight/{d}"] = w
            cells.append(f"{w:.3f}")
        rows.append(cells)
    if reference in by_method:
        ref = [o.final_return for o in by_method[reference]]
        for method in sorted(by_method):
            if method != reference:
                other = [o.final_return for o in by_method[method]]
                metrics[f"stats/p_value/{reference}_vs_{method}"] = welch_p_value(ref, other)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    pvals = {k: v for k, v in metrics.items() if k.startswith("stats/p_value/")}
    if pvals:
        lines.append("")
        lines += [f"Welch p-value {k.removeprefix('stats/p_value/')}: {v:.3g}" for k, v in pvals.items()]
    return metrics, "\n".join(lines)


def outcome_from_result(config: dict[str, Any], metrics: dict[str, Any]) -> TrialOutcome:
    weights = {
        k.split("/")[1]: float(v)
        for k, v in metrics.items()
        if k.startswith("feasibility/") and k.endswith("/mean_weight")
    }
    trial = config["trial"]
    return TrialOutcome(trial["method"], int(trial["seed"]), float(metrics["eval/final_return"]), weights)
