"""The statistics of every table: mean +- std per method over seeds, Welch p-values
(Holm-corrected), IQM with stratified bootstrap CIs and the probability of improvement (Agarwal
et al. 2021, the rliable definitions, computed here with numpy and scipy), mean weights per
demonstrator, and the same along the learning curves. The sweep's analysis run (``summarise``)
and ``harness report`` both compute them here, over harness.results.TrialRecord."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from scipy import stats

from harness.results import TrialRecord

REFERENCE = "ours"
"""The method every baseline is compared with, where a sweep has it."""

REFERENCES = (REFERENCE, "ours-tuned", "ours-paper", "oracle")
"""The method under test, in order of precedence: ours, else its label-chosen or paper variant,
else the oracle (a power check: the oracle against uniform weights)."""


def reference_method(records: Sequence[TrialRecord]) -> str:
    """The first of ``REFERENCES`` that the records hold (``ours`` where they hold none)."""
    methods = {r.method for r in records}
    return next((m for m in REFERENCES if m in methods), REFERENCE)


GROUP_IGNORED = ("setting", "method", "seed")

METHOD_OWNED = ("fmdp.", "weights.", "imitation")
"""What a method may bring of its own (algos.trial.METHODS: the stage-1 options of ``ours``'s
variants, the stage 2 of ``sail`` and ``dcc``): keys starting so that vary only from one method to
another label nothing. Any other key that varies (the demonstrations' draw or build, stage 2's
options, the budget) labels the trials, whichever methods it varies between."""


def reads(config: Mapping[str, Any], key: str) -> bool:
    """Whether a trial of this flattened config (values as dumped or as logged strings) reads the
    field ``key`` (algos.trial.sections_read: not the options of another stage 2, nor stage 1's
    in a method without one); True for a method or a section no longer known."""
    from algos.trial import METHODS, TrialConfig, sections_read

    method, section = str(config.get("method", "")), key.split(".", 1)[0]
    if method not in METHODS or section not in TrialConfig.model_fields:
        return True
    acquisition = str(config.get("acquisition")) != "None" or any(k.startswith("acquisition.") for k in config)
    imitation = METHODS[method].imitation or str(config.get("imitation", "gaifo"))
    return section in sections_read(method, imitation, acquisition)


def config_labels(configs: Sequence[dict[str, Any]]) -> list[str]:
    """One label per (flattened) trial config: the keys that vary across the configs of its
    setting other than setting, method and seed, as ``k=v, k=v`` (sorted), or ``default`` when
    none vary. A key of ``METHOD_OWNED`` that varies only from one method to another (the stage-1
    options ``ours-tuned`` brings) belongs to the method and labels nothing, so those methods stay
    comparable within one config; any other key that varies labels the trials, even where it
    varies only between methods (two sweeps pooled, one of them on another demonstration draw).
    A key that a config's trial does not read (``reads``: the options of another stage 2) does
    not count as varying there. ``imitation`` belongs only to the methods that are a stage 2
    of their own (``sail``, ``dcc``): where it varies among the other methods (``ours`` with the
    goal VAE beside ``gail`` with GAIfO) it labels the trials."""
    from algos.trial import METHODS

    unread = [{k for k in c if not reads(c, k)} for c in configs]
    labels = [""] * len(configs)
    by_setting: dict[Any, list[int]] = {}
    for i, c in enumerate(configs):
        by_setting.setdefault(c.get("setting"), []).append(i)
    for members in by_setting.values():

        def varies(k: str, group: Sequence[int]) -> bool:
            return len({str(configs[i].get(k)) for i in group if k not in unread[i]}) > 1

        by_method: dict[Any, list[int]] = {}
        for i in members:
            by_method.setdefault(configs[i].get("method"), []).append(i)

        def own_stage2(i: int) -> bool:
            method = METHODS.get(str(configs[i].get("method")))
            return method is not None and method.imitation is not None

        borrowed = [i for i in members if not own_stage2(i)]  # the trial's `imitation` is their stage 2
        keys = sorted(
            k
            for k in {k for i in members for k in configs[i]}
            if k not in GROUP_IGNORED
            and varies(k, members)
            and (
                not k.startswith(METHOD_OWNED)
                or any(varies(k, g) for g in by_method.values())
                or (k == "imitation" and varies(k, borrowed))
            )
        )
        for i in members:
            labels[i] = ", ".join(f"{k}={configs[i].get(k)}" for k in keys) or "default"
    return labels


def metric_safe(label: str) -> str:
    """A config label as an MLflow metric-name part (alphanumerics, _ - . space : /)."""
    return label.replace("=", ":").replace(", ", " ")


def welch_p_value(a: Sequence[float], b: Sequence[float]) -> float:
    """Two-sided Welch's t-test p-value (unequal variances); nan with fewer than 2 per side, and
    where neither side varies (the test's statistic is then 0 / 0 or infinite: all-or-none success
    rates, say), which is no test."""
    if len(a) < 2 or len(b) < 2:
        return float("nan")
    if np.ptp(np.asarray(a, dtype=float)) == 0 and np.ptp(np.asarray(b, dtype=float)) == 0:
        return float("nan")
    return float(stats.ttest_ind(np.asarray(a), np.asarray(b), equal_var=False).pvalue)


def holm(p_values: dict[str, float]) -> dict[str, float]:
    """Holm-Bonferroni adjusted p-values (step-down, monotone, capped at 1). A nan p (a comparison
    that could not be tested: fewer than 2 seeds a side, or no spread) stays nan and still counts
    in the family, ranked last as p = 1 would be: the others are corrected over every comparison
    that was planned, not only over those that could be tested."""
    finite = sorted((v, k) for k, v in p_values.items() if np.isfinite(v))
    m = len(p_values)
    out = {k: float("nan") for k in p_values}
    running = 0.0
    for i, (v, k) in enumerate(finite):
        running = max(running, min(1.0, (m - i) * v))
        out[k] = running
    return out


def iqm(x: Sequence[float]) -> float:
    """Interquartile mean as rliable computes it: scipy's trim_mean cutting floor(n / 4) runs from
    each end, no fractional weights (with 10 runs the mean of the middle 6)."""
    return float(stats.trim_mean(np.asarray(x, dtype=np.float64), 0.25))


def stratified_bootstrap_ci(
    groups: Sequence[Sequence[float]],
    statistic: Callable[[Any], float] = iqm,
    reps: int = 2000,
    seed: int = 0,
    level: float = 0.95,
) -> tuple[float, float]:
    """Percentile CI of ``statistic`` over the pooled runs, resampling runs within each group
    (a group: one setting's seeds) with replacement, as rliable's stratified bootstrap; with one
    group (every table here: one method's seeds on one setting) a percentile bootstrap over seeds."""
    rng = np.random.default_rng(seed)
    arrays = [np.asarray(g, dtype=np.float64) for g in groups]
    vals = np.empty(reps)
    for r in range(reps):
        vals[r] = statistic(np.concatenate([a[rng.integers(len(a), size=len(a))] for a in arrays]))
    lo, hi = np.quantile(vals, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def probability_of_improvement(x: Sequence[float], y: Sequence[float]) -> float:
    """P(X > Y) + P(X = Y) / 2 for one run of each: the Mann-Whitney U of x over y, / (n m); nan
    where a run's value is nan."""
    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return float("nan")
    greater = (a[:, None] > b[None, :]).sum() + 0.5 * (a[:, None] == b[None, :]).sum()
    return float(greater / (len(a) * len(b)))


Key = tuple[str, str, str]
"""(setting, config, method): one group of seeds."""


def groups(records: Sequence[TrialRecord]) -> dict[Key, list[TrialRecord]]:
    """The records by (setting, config, method), in the records' order."""
    out: dict[Key, list[TrialRecord]] = defaultdict(list)
    for r in records:
        out[(r.setting, r.config, r.method)].append(r)
    return dict(out)


@dataclass(frozen=True)
class ReturnSummary:
    """The final returns of one group of seeds."""

    n: int
    mean: float
    std: float
    """Sample std (ddof 1); 0 with one seed."""
    iqm: float
    ci: tuple[float, float] | None
    """The IQM's 95% stratified bootstrap CI; None with one seed."""


def mean_std(returns: Sequence[float]) -> tuple[float, float]:
    """Mean and sample std (ddof 1; 0 with one value)."""
    x = [float(v) for v in returns]
    return float(np.mean(x)), float(np.std(x, ddof=1)) if len(x) > 1 else 0.0


def describe(returns: Sequence[float]) -> ReturnSummary:
    x = [float(v) for v in returns]
    mean, std = mean_std(x)
    return ReturnSummary(len(x), mean, std, iqm(x), stratified_bootstrap_ci([x]) if len(x) > 1 else None)


@dataclass(frozen=True)
class Comparison:
    """The reference method against one other in the same setting and config."""

    other: str
    p: float
    """Welch's two-sided p over seeds (nan with fewer than 2 seeds a side)."""
    p_holm: float
    """Holm-corrected over the comparisons of the group."""
    prob_improvement: float


def compare(reference: Sequence[float], others: Mapping[str, Sequence[float]]) -> dict[str, Comparison]:
    """The reference's final returns against each other method's, Holm over ``others``; sorted by name."""
    raw = {m: welch_p_value(reference, y) for m, y in sorted(others.items())}
    adj = holm(raw)
    return {m: Comparison(m, raw[m], adj[m], probability_of_improvement(reference, others[m])) for m in raw}


def success_rates(records: Sequence[TrialRecord]) -> dict[str, list[float]]:
    """Each method's final success rates over its seeds, where every record has one (the
    imitator defines success); {} otherwise."""
    if not records or any(r.final_success is None for r in records):
        return {}
    out: dict[str, list[float]] = defaultdict(list)
    for r in records:
        out[r.method].append(float(cast(float, r.final_success)))
    return dict(out)


def mean_weight(records: Sequence[TrialRecord], demonstrator: str) -> float:
    """A demonstrator's mean weight over the records (nan where a record has none)."""
    return float(np.mean([r.mean_weights.get(demonstrator, np.nan) for r in records]))


def demonstrators_of(records: Sequence[TrialRecord]) -> list[str]:
    return sorted({d for r in records for d in r.mean_weights})


def summarise(records: Sequence[TrialRecord], reference: str | None = None) -> tuple[dict[str, float], str]:
    """Metrics for the parent run and markdown tables of returns and weights per method, one per
    setting and config. With a single group the metrics are ``summary/<method>/...`` and
    ``stats/.../<reference>_vs_<method>``; with several, ``<setting>/<config>/`` comes after
    ``summary/`` and ``stats/<kind>/``. Holm's correction runs within each group. The reference
    is ``reference_method``'s unless given."""
    if not records:  # stopped before any trial finished
        return {}, "No trial finished."
    reference = reference or reference_method(records)
    by_group: dict[tuple[str, str], list[TrialRecord]] = defaultdict(list)
    for o in records:
        by_group[(o.setting, o.config)].append(o)
    if len(by_group) <= 1:
        return _summarise_group(records, "", reference)
    metrics: dict[str, float] = {}
    parts = []
    for (setting, config), group in sorted(by_group.items()):
        m, table = _summarise_group(group, f"{setting}/{metric_safe(config)}/", reference)
        metrics.update(m)
        parts.append(f"{setting}, {config}:\n\n{table}")
    return metrics, "\n\n".join(parts)


def common_steps(curves: Sequence[Sequence[tuple[int, float]]]) -> np.ndarray:
    """The steps at which to average several seeds' curves: every step any of them evaluated
    within the span all of them cover (from the latest first evaluation to the earliest last), so
    that no seed's curve is extended past its own end."""
    low, high = max(c[0][0] for c in curves), min(c[-1][0] for c in curves)
    return np.array(sorted({t for c in curves for t, _ in c if low <= t <= high}), dtype=float)


def mean_curves(records: Sequence[TrialRecord]) -> dict[str, list[tuple[int, float]]]:
    """Each group's mean learning curve over its seeds and its band (mean -+ one std), at the
    ``common_steps`` of its seeds' curves (each interpolated there): ``curve/<method>/mean``,
    ``.../lower`` and ``.../upper`` (``curve/<setting>/<config>/<method>/...`` where there are
    several groups), for the parent run, so that its row alone compares the methods in MLflow's
    chart view."""
    by_group = groups(records)
    several = len({(s, c) for s, c, _ in by_group}) > 1
    out: dict[str, list[tuple[int, float]]] = {}
    for (setting, config, method), rs in sorted(by_group.items()):
        curves = [r.curve for r in rs if r.curve]
        if not curves:
            continue
        steps = common_steps(curves)
        prefix = f"curve/{setting}/{metric_safe(config)}/{method}" if several else f"curve/{method}"
        values = np.array(
            [np.interp(steps, [t for t, _ in c], [y for _, y in c]) for c in curves], dtype=float
        ).T.reshape(len(steps), len(curves))
        mean = values.mean(axis=1)
        std = values.std(axis=1, ddof=1) if len(curves) > 1 else np.zeros(len(steps))
        for name, ys in (("mean", mean), ("lower", mean - std), ("upper", mean + std)):
            out[f"{prefix}/{name}"] = [(int(t), float(y)) for t, y in zip(steps, ys)]
    return out


def _summarise_group(records: Sequence[TrialRecord], group: str, reference: str) -> tuple[dict[str, float], str]:
    by_method: dict[str, list[TrialRecord]] = defaultdict(list)
    for o in records:
        by_method[o.method].append(o)
    demonstrators = demonstrators_of(records)
    returns = {m: [o.final_return for o in by_method[m]] for m in sorted(by_method)}
    success = success_rates(records)
    metrics: dict[str, float] = {}
    feasible = _feasible_labels(records)
    with_iqm = min(len(v) for v in returns.values()) >= MIN_SEEDS_FOR_IQM
    header = ["method", "seeds", "expected return (mean +- std)"]
    header += ["success rate (mean +- std)"] if success else []
    header += [f"w({d}{'*' if feasible.get(d) else ''})" for d in demonstrators]
    header += ["IQM [95% bootstrap CI]"] if with_iqm else []
    rows = []
    for method, rets in returns.items():
        s = describe(rets)
        metrics[f"summary/{group}{method}/return_mean"] = s.mean
        metrics[f"summary/{group}{method}/return_std"] = s.std
        cells = [method, str(s.n), f"{s.mean:.2f} +- {s.std:.2f}"]
        if success:
            rate, spread = mean_std(success[method])
            metrics[f"summary/{group}{method}/success_mean"] = rate
            cells.append(f"{rate:.2f} +- {spread:.2f}")
        for d in demonstrators:
            w = mean_weight(by_method[method], d)
            metrics[f"summary/{group}{method}/mean_weight/{d}"] = w
            cells.append(f"{w:.3f}")
        metrics[f"summary/{group}{method}/return_iqm"] = s.iqm
        if s.ci is not None:
            metrics[f"summary/{group}{method}/return_iqm_ci_low"] = s.ci[0]
            metrics[f"summary/{group}{method}/return_iqm_ci_high"] = s.ci[1]
        if with_iqm:
            cells.append(f"{s.iqm:.2f} [{s.ci[0]:.2f}, {s.ci[1]:.2f}]" if s.ci is not None else f"{s.iqm:.2f}")
        rows.append(cells)
    notes = []
    if reference in returns:
        ref = returns[reference]
        comparisons = compare(ref, {m: y for m, y in returns.items() if m != reference})
        for method, c in comparisons.items():
            # the parent run logs no probability of improvement over a single run
            pi = c.prob_improvement if min(len(ref), len(returns[method])) > 1 else float("nan")
            metrics[f"stats/p_value/{group}{reference}_vs_{method}"] = c.p
            metrics[f"stats/prob_improvement/{group}{reference}_vs_{method}"] = pi
            metrics[f"stats/p_value_holm/{group}{reference}_vs_{method}"] = c.p_holm
            if min(len(ref), len(returns[method])) < 2:
                notes.append(
                    f"{reference} vs {method}: no p-value from {len(ref)} and {len(returns[method])} seeds "
                    "(Welch's test needs 2 seeds a method)"
                )
                continue
            notes.append(
                f"{reference} vs {method}: Welch p = {c.p:.3g}, Holm-corrected {c.p_holm:.3g} "
                f"({len(comparisons)} comparisons), P({reference} > {method}) = {pi:.2f}"
            )
        if success and reference in success:
            for method, c in compare(success[reference], {m: y for m, y in success.items() if m != reference}).items():
                metrics[f"stats/success_p_value/{group}{reference}_vs_{method}"] = c.p
                notes.append(
                    f"{reference} vs {method}, success rate: Welch p = {c.p:.3g}, Holm-corrected {c.p_holm:.3g}"
                )
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += ["", budget_line(records)]
    if any(feasible.get(d) for d in demonstrators):
        lines.append(
            "* the demonstrators the setting labels feasible (only the oracle and its complement, "
            "infeasible, read the labels)."
        )
    if not with_iqm:
        lines.append(
            f"IQM and its bootstrap CI are left out under {MIN_SEEDS_FOR_IQM} seeds a method (too few seeds for "
            "the middle half to be a steady estimate)."
        )
    if notes:
        lines.append("")
        lines += notes
        lines.append(
            "Welch p: the two-sided t-test of the final returns over seeds (unequal variances); Holm corrects "
            f"it over the group's comparisons, and a difference is called significant where the Holm-corrected "
            f"p is under 0.05; P({reference} > other): the share of seed pairs in which the first ends higher, "
            "a tie counting half."
        )
    return metrics, "\n".join(lines)


MIN_SEEDS_FOR_IQM = 10
"""Below this many seeds a method, the IQM and a bootstrap CI over them mean little, so tables
leave them out (the evaluation protocol: IQM and CIs only with 10 or more runs per cell)."""


def _feasible_labels(records: Sequence[TrialRecord]) -> dict[str, bool]:
    """Each demonstrator's feasibility label in the records' setting (empty where it is unknown)."""
    from envs import SETTINGS

    names = {r.setting for r in records}
    if len(names) != 1 or next(iter(names)) not in SETTINGS:
        return {}
    return {d.name: d.feasible for d in SETTINGS[next(iter(names))].demonstrators}


def budget_line(records: Sequence[TrialRecord]) -> str:
    """One line: each trial's stage-2 budget (from the records' params), where the records say it."""
    budgets = set()
    for r in records:
        imitation = r.params.get("imitation", "gaifo")
        if imitation == "goal_vae":
            budgets.add(f"{int(r.params.get('goal_vae.iterations', 0)):,} goal-VAE iterations")
        elif imitation == "dcc" and "dcc.epochs" in r.params:
            budgets.add(f"{int(r.params['dcc.epochs'])} DCC epochs of {int(r.params['dcc.steps_per_epoch']):,} steps")
        elif f"{imitation}.steps" in r.params:
            budgets.add(
                f"{int(r.params[f'{imitation}.steps']):,} {'SAIL' if imitation == 'sail' else 'GAIfO'} environment steps"
            )
    return f"Budget per trial: {' / '.join(sorted(budgets))}." if budgets else "Budget per trial: not recorded."


def curve_unit(record: TrialRecord) -> str:
    """What the steps of a record's learning curve count (algos.trial.TrialConfig.stage2_steps):
    GAIfO's and SAIL's environment steps, the goal VAE's training iterations, DCC's gradient steps
    of its action maps. Curves are compared step by step only where they count the same thing."""
    imitation = record.params.get("imitation", "gaifo")
    return {"goal_vae": "goal-VAE iterations", "dcc": "DCC gradient steps"}.get(imitation, "environment steps")


@dataclass
class BudgetComparison:
    """The reference against one baseline at every step that all their trials evaluated."""

    setting: str
    config: str
    reference: str
    baseline: str
    steps: np.ndarray
    ref: np.ndarray  # the reference's returns (seeds, steps)
    other: np.ndarray
    p: np.ndarray  # Welch p per step
    unit: str = "environment steps"  # what the steps count (curve_unit)

    def significant(self) -> np.ndarray:
        """Steps where the reference's mean is above the baseline's at p < 0.05 (not corrected over steps)."""
        return (self.ref.mean(axis=0) > self.other.mean(axis=0)) & (self.p < 0.05)


def budget_comparisons(records: Sequence[TrialRecord], reference: str | None = None) -> list[BudgetComparison]:
    """Along the learning curves: at an evaluated step t, every trial's evaluation there is what a
    trial with budget t would have ended on, so Welch's p over seeds at t says whether that
    budget would have put the reference (``reference_method``'s unless given) above the baseline.
    A baseline whose curves count other steps than the reference's (``curve_unit``: DCC's map
    updates against GAIfO's environment steps) is not compared along them."""
    reference = reference or reference_method(records)
    by_key = groups(records)
    out = []
    for (setting, config, method), rs in by_key.items():
        ref = by_key.get((setting, config, reference))
        if method == reference or not ref or len(ref) < 2 or len(rs) < 2:
            continue
        if len({curve_unit(r) for r in ref + rs}) > 1:
            continue
        curves = [dict(r.curve) for r in ref + rs]
        common = sorted(set.intersection(*(set(c) for c in curves)) - {0})
        if not common:
            continue
        ys = np.array([[c[t] for t in common] for c in curves])
        mine, other = ys[: len(ref)], ys[len(ref) :]
        p = np.array([welch_p_value(list(mine[:, i]), list(other[:, i])) for i in range(len(common))])
        out.append(
            BudgetComparison(setting, config, reference, method, np.array(common), mine, other, p, curve_unit(rs[0]))
        )
    return out


def block_means(records: Sequence[TrialRecord], blocks: int = 5) -> tuple[float, list[float]] | None:
    """The mean return over each of ``blocks`` equal blocks of the budget (each run's evaluations
    in (k, k+1] x budget / blocks averaged, then the runs; nan where none), steadier than one
    evaluation, and the budget: the shortest of the records' curves. None without evaluations."""
    end = min(max((t for t, _ in r.curve), default=0) for r in records)
    if end <= 0:
        return None
    edges = np.linspace(0, end, blocks + 1)
    per_run = np.array(
        [
            [np.mean([y for t, y in r.curve if lo < t <= hi] or [np.nan]) for lo, hi in zip(edges[:-1], edges[1:])]
            for r in records
        ]
    )
    return float(end), [float(col[np.isfinite(col)].mean()) if np.isfinite(col).any() else np.nan for col in per_run.T]
