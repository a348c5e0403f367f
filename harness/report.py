"""`harness report EXPERIMENT`: a markdown report with the paper-style tables and PNG plots, read
back from MLflow (the sweep's analysis parent run and its trial runs), written to a folder and
logged as artifacts of the parent run under ``report/``. `harness report results/EXPERIMENT` reads
the same from a committed results file (harness.results) instead, without the MLflow store.

Groups: trials are grouped by setting, by "config" (the params that vary across the sweep's trial
runs other than method and seed, e.g. ``weights.sigma=5``) and by method; a group's seeds are its
samples. Statistics are harness.analysis's: mean +- std, IQM with a 95% stratified bootstrap CI,
Welch p-values of ours against each baseline in the same setting and config (Holm-corrected over
those comparisons) and the probability of improvement.

Several experiments can be reported together (a sweep and its profiles, e.g. ``walker2d-methods``
and ``walker2d-methods-oracle``): their trial runs are pooled, and the files go to the first
experiment's analysis run.

The budget section reads ours against each baseline along the learning curves: at an evaluated
step t, every trial's evaluation there is what a trial with budget t would have ended on (nothing
in GAIfO depends on the total step count), so the Welch p-value over seeds at t answers "would
this budget have given ours > baseline at p < 0.05?" for every budget up to the one run.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from harness.analysis import (  # noqa: E402
    config_labels,
    holm,
    iqm,
    probability_of_improvement,
    stratified_bootstrap_ci,
    welch_p_value,
)
from harness.errors import UsageError  # noqa: E402
from harness.tracking import client  # noqa: E402

REFERENCE = "ours"


@dataclass
class TrialRun:
    run_id: str
    setting: str
    method: str
    seed: int
    params: dict[str, str]
    final_return: float
    best_return: float
    curve: list[tuple[int, float]]
    weights: dict[str, float]
    config: str = ""


@dataclass
class Report:
    experiment: str
    parent_run_id: str | None
    markdown: str
    figures: dict[str, Any] = field(default_factory=dict)
    runs: list[TrialRun] = field(default_factory=list)


def _fmt(x: float, digits: int = 2) -> str:
    return "nan" if not math.isfinite(x) else f"{x:.{digits}f}"


def load_runs(experiment: str, parent_run_id: str | None = None) -> tuple[str, list[TrialRun]]:
    """The parent run (the latest analysis run, or ``parent_run_id``) and its finished trial runs."""
    parent_run_id, runs = _load_experiment(experiment, parent_run_id)
    return parent_run_id, _labelled(runs)


def load_experiments(experiments: list[str]) -> tuple[str, list[TrialRun]]:
    """The trial runs of each experiment's latest analysis run, pooled; the first one's parent run."""
    if not experiments:
        raise UsageError("name at least one experiment")
    parents, runs = [], []
    for name in experiments:
        parent, rs = _load_experiment(name, None)
        parents.append(parent)
        runs += rs
    return parents[0], _labelled(runs)


def is_results_path(name: str) -> bool:
    """Whether a ``harness report`` argument names a results file (or its folder), not an experiment."""
    return Path(name).exists() or name.endswith(".json") or "/" in name


def load_results(path: str | Path) -> tuple[dict[str, Any], list[TrialRun]]:
    """The header (experiment, description, git commit, demonstration hashes) and the trials of a
    ``results/<experiment>/trials.json`` (harness.results), or of the folder holding it, as the
    report's trial runs: the same params the MLflow runs carry (the flattened config, as strings)."""
    import json

    from harness.config import flatten

    path = Path(path)
    file = path / "trials.json" if path.is_dir() else path
    if not file.is_file():
        raise UsageError(f"no results file {file}")
    try:
        body = json.loads(file.read_text())
        header = {k: body[k] for k in ("experiment", "description", "git_commit", "demonstrations")}
        runs = []
        for t in body["trials"]:
            cfg = t["trial"]
            runs.append(
                TrialRun(
                    f"{body['experiment']}/{cfg['method']}-seed{cfg['seed']}",
                    cfg["setting"],
                    cfg["method"],
                    int(cfg["seed"]),
                    {k: str(v) for k, v in flatten(cfg).items()},
                    float(t["final_return"]),
                    float(t["best_return"]),
                    sorted((int(step), float(x)) for step, x in (t.get("curve") or [])),
                    {k: float(v) for k, v in t["mean_weights"].items()},
                )
            )
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise UsageError(f"{file} is not a results file of harness sweep --results ({exc})") from None
    if not runs:
        raise UsageError(f"{file} holds no trials")
    return header, runs


def partially_logged(runs: list[TrialRun]) -> list[str]:
    """Params that only some runs logged, with one value wherever logged: runs from before an
    option existed (pooled experiments of different versions). They do not split the groups."""
    keys = {k for r in runs for k in r.params}
    return sorted(
        k
        for k in keys
        if any(k not in r.params for r in runs) and len({r.params[k] for r in runs if k in r.params}) == 1
    )


def _labelled(runs: list[TrialRun]) -> list[TrialRun]:
    """Each run's config label (what varies besides method and seed), sorted for the tables."""
    skip = set(partially_logged(runs))
    configs = [{k: v for k, v in r.params.items() if k not in skip} for r in runs]
    for r, label in zip(runs, config_labels(configs)):
        r.config = label
    return sorted(runs, key=lambda r: (r.setting, r.config, r.method, r.seed))


def _load_experiment(experiment: str, parent_run_id: str | None) -> tuple[str, list[TrialRun]]:
    c = client()
    exp = c.get_experiment_by_name(experiment)
    if exp is None:
        raise UsageError(f"no MLflow experiment {experiment!r} in {c.tracking_uri}")
    if parent_run_id is None:
        parents = c.search_runs(
            [exp.experiment_id], "tags.role = 'analysis'", order_by=["attributes.start_time DESC"], max_results=1
        )
        if not parents:
            raise UsageError(f"experiment {experiment!r} has no sweep analysis run")
        parent_run_id = parents[0].info.run_id
    children = c.search_runs([exp.experiment_id], f"tags.mlflow.parentRunId = '{parent_run_id}'", max_results=10000)
    runs = []
    for r in children:
        m = r.data.metrics
        if r.info.status != "FINISHED" or "eval/final_return" not in m:
            continue
        curve = [(h.step, h.value) for h in c.get_metric_history(r.info.run_id, "eval/return")]
        weights = {
            k.split("/")[1]: v for k, v in m.items() if k.startswith("feasibility/") and k.endswith("/mean_weight")
        }
        runs.append(
            TrialRun(
                r.info.run_id,
                r.data.params.get("setting", r.data.tags.get("setting", "?")),
                r.data.params.get("method", r.data.tags.get("method", "?")),
                int(r.data.params.get("seed", 0)),
                dict(r.data.params),
                float(m["eval/final_return"]),
                float(m.get("eval/best_return", m["eval/final_return"])),
                sorted(curve),
                weights,
            )
        )
    if not runs:
        raise UsageError(f"experiment {experiment!r}: the analysis run {parent_run_id} has no finished trial runs")
    return parent_run_id, runs


def _groups(runs: list[TrialRun]) -> dict[tuple[str, str, str], list[TrialRun]]:
    out: dict[tuple[str, str, str], list[TrialRun]] = defaultdict(list)
    for r in runs:
        out[(r.setting, r.config, r.method)].append(r)
    return dict(out)


def returns_table(runs: list[TrialRun]) -> str:
    lines = [
        "| setting | config | method | seeds | final return (mean +- std) | IQM [95% CI] | best return (mean) |",
        "|---|---|---|---|---|---|---|",
    ]
    for (setting, config, method), rs in _groups(runs).items():
        x = [r.final_return for r in rs]
        if len(x) > 1:  # one seed has no spread and no CI: say so rather than print +- 0
            lo, hi = stratified_bootstrap_ci([x])
            ret, ci = f"{_fmt(float(np.mean(x)))} +- {_fmt(float(np.std(x, ddof=1)))}", f" [{_fmt(lo)}, {_fmt(hi)}]"
        else:
            ret, ci = f"{_fmt(x[0])} (one seed)", ""
        lines.append(
            f"| {setting} | {config} | {method} | {len(x)} | {ret} | {_fmt(iqm(x))}{ci} | "
            f"{_fmt(float(np.mean([r.best_return for r in rs])))} |"
        )
    return "\n".join(lines)


def stats_table(runs: list[TrialRun]) -> str:
    """Ours against each baseline in the same setting and config."""
    groups = _groups(runs)
    lines = [
        f"| setting | config | {REFERENCE} vs | Welch p | Holm-corrected p | P({REFERENCE} > other) |",
        "|---|---|---|---|---|---|",
    ]
    for setting, config in sorted({(s, c) for s, c, _ in groups}):
        ref = groups.get((setting, config, REFERENCE))
        if not ref:
            continue
        x = [r.final_return for r in ref]
        raw, pi = {}, {}
        for (s, c, method), rs in groups.items():
            if (s, c) == (setting, config) and method != REFERENCE:
                y = [r.final_return for r in rs]
                raw[method] = welch_p_value(x, y)
                pi[method] = probability_of_improvement(x, y)
        for method, adj in sorted(holm(raw).items()):
            lines.append(f"| {setting} | {config} | {method} | {raw[method]:.3g} | {adj:.3g} | {_fmt(pi[method])} |")
    return "\n".join(lines) if len(lines) > 2 else "(no comparison: the sweep has no `ours` trials or no baseline)"


@dataclass
class BudgetComparison:
    """Ours against one baseline at every step that all their trials evaluated."""

    setting: str
    config: str
    baseline: str
    steps: np.ndarray
    ours: np.ndarray  # (seeds, steps)
    other: np.ndarray
    p: np.ndarray  # Welch p per step

    def significant(self) -> np.ndarray:
        """Steps where ours' mean is above the baseline's at p < 0.05 (not corrected over steps)."""
        return (self.ours.mean(axis=0) > self.other.mean(axis=0)) & (self.p < 0.05)


def budget_comparisons(runs: list[TrialRun]) -> list[BudgetComparison]:
    groups = _groups(runs)
    out = []
    for (setting, config, method), rs in groups.items():
        ref = groups.get((setting, config, REFERENCE))
        if method == REFERENCE or not ref or len(ref) < 2 or len(rs) < 2:
            continue
        curves = [dict(r.curve) for r in ref + rs]
        common = sorted(set.intersection(*(set(c) for c in curves)) - {0})
        if not common:
            continue
        ys = np.array([[c[t] for t in common] for c in curves])
        ours, other = ys[: len(ref)], ys[len(ref) :]
        p = np.array([welch_p_value(ours[:, i], other[:, i]) for i in range(len(common))])
        out.append(BudgetComparison(setting, config, method, np.array(common), ours, other, p))
    return out


def budget_table(runs: list[TrialRun], rows: int = 8) -> str:
    """Per baseline: the first evaluated budget at which ours is above it at p < 0.05 and how
    often that holds at the later evaluations, then mean returns and p at evenly spaced budgets."""
    comparisons = budget_comparisons(runs)
    if not comparisons:
        return "(no comparison along the curves: the sweep needs `ours` and a baseline with 2+ seeds each)"
    lines = [
        f"| setting | config | {REFERENCE} vs | first budget with {REFERENCE} above it at p < 0.05 | "
        "evaluations from there on where it holds |",
        "|---|---|---|---|---|",
    ]
    for b in comparisons:
        sig = b.significant()
        if sig.any():
            first = int(np.argmax(sig))
            first_cell, later = f"{b.steps[first]:,}", f"{int(sig[first:].sum())} of {len(sig) - first}"
        else:
            first_cell, later = f"none up to {b.steps[-1]:,}", "-"
        lines.append(f"| {b.setting} | {b.config} | {b.baseline} | {first_cell} | {later} |")
    lines += [
        "",
        "| setting | config | " + f"{REFERENCE} vs | budget | mean {REFERENCE} | mean other | Welch p |",
        "|---|---|---|---|---|---|---|",
    ]
    for b in comparisons:
        idx = sorted(set(np.linspace(0, len(b.steps) - 1, min(rows, len(b.steps))).round().astype(int)))
        for i in idx:
            lines.append(
                f"| {b.setting} | {b.config} | {b.baseline} | {b.steps[i]:,} | {_fmt(float(b.ours[:, i].mean()))} | "
                f"{_fmt(float(b.other[:, i].mean()))} | {b.p[i]:.3g} |"
            )
    return "\n".join(lines)


def block_means_table(runs: list[TrialRun], blocks: int = 5) -> str:
    """Per method: the mean return over each of ``blocks`` equal blocks of the budget (each run's
    evaluations in (k, k+1] x budget / blocks averaged, then the runs), steadier than one
    evaluation. The budget is the shortest of the group's curves."""
    lines = [
        "| setting | config | method | seeds | blocks | mean return per block |",
        "|---|---|---|---|---|---|",
    ]
    for (setting, config, method), rs in _groups(runs).items():
        end = min(max((t for t, _ in r.curve), default=0) for r in rs)
        if end <= 0:  # a run without evaluations after step 0
            continue
        edges = np.linspace(0, end, blocks + 1)
        per_run = np.array(
            [
                [np.mean([y for t, y in r.curve if lo < t <= hi] or [np.nan]) for lo, hi in zip(edges[:-1], edges[1:])]
                for r in rs
            ]
        )
        means = [col[np.isfinite(col)].mean() if np.isfinite(col).any() else np.nan for col in per_run.T]
        cells = " / ".join(_fmt(float(x), 0) if np.isfinite(x) else "-" for x in means)
        lines.append(
            f"| {setting} | {config} | {method} | {len(rs)} | {blocks} x {end / blocks:,.0f} steps | {cells} |"
        )
    return "\n".join(lines)


def budget_figure(runs: list[TrialRun]) -> Any:
    """Welch p of ours against each baseline over the budget (log scale), with the 0.05 line;
    filled markers where ours' mean is above the baseline's."""
    comparisons = budget_comparisons(runs)
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for b in comparisons:
        above = b.ours.mean(axis=0) > b.other.mean(axis=0)
        label = f"{b.setting}: {REFERENCE} vs {b.baseline}" + ("" if b.config == "default" else f" ({b.config})")
        (line,) = ax.plot(b.steps, b.p, label=label)
        ax.scatter(b.steps[above], b.p[above], color=line.get_color(), s=14)
        ax.scatter(b.steps[~above], b.p[~above], facecolors="none", edgecolors=line.get_color(), s=14)
    ax.axhline(0.05, color="black", linestyle="--", linewidth=1)
    ax.set_yscale("log")
    ax.set_xlabel("budget: environment steps")
    ax.set_ylabel("Welch p over seeds")
    ax.set_title(f"{REFERENCE} against each baseline over the budget (filled: {REFERENCE} ahead)")
    if comparisons:
        ax.legend(fontsize=8)
    return fig


def weights_table(runs: list[TrialRun]) -> str:
    demonstrators = sorted({d for r in runs for d in r.weights})
    if not demonstrators:
        return "(no weights recorded)"
    lines = [
        "| setting | config | method | " + " | ".join(f"w({d})" for d in demonstrators) + " |",
        "|---|---|---|" + "---|" * len(demonstrators),
    ]
    for (setting, config, method), rs in _groups(runs).items():
        cells = [_fmt(float(np.mean([r.weights.get(d, np.nan) for r in rs])), 3) for d in demonstrators]
        lines.append(f"| {setting} | {config} | {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def pivot_table(runs: list[TrialRun]) -> str | None:
    """With exactly one varying config param (e.g. demo_percentage, as the paper's Table 2):
    methods as rows, its values as columns, mean +- std of the final return."""
    if any(r.config == "default" or "," in r.config for r in runs):
        return None  # nothing varies, or more than one thing does
    keys = {r.config.split("=")[0] for r in runs}
    if len(keys) != 1:
        return None
    (key,) = keys
    values = sorted({r.params[key] for r in runs}, key=lambda v: (_num(v), v))
    lines = []
    for setting in sorted({r.setting for r in runs}):
        lines += [f"{setting}, final return by {key}:", ""]
        lines += ["| method | " + " | ".join(values) + " |", "|---|" + "---|" * len(values)]
        for method in sorted({r.method for r in runs if r.setting == setting}):
            cells = []
            for v in values:
                x = [r.final_return for r in runs if (r.setting, r.method, r.params[key]) == (setting, method, v)]
                if len(x) > 1:
                    cells.append(f"{_fmt(float(np.mean(x)))} +- {_fmt(float(np.std(x, ddof=1)))}")
                else:
                    cells.append(_fmt(x[0]) if x else "-")
            lines.append(f"| {method} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _num(v: str) -> float:
    try:
        return float(v)
    except ValueError:
        return math.inf


def learning_curves(runs: list[TrialRun]) -> Any:
    """Expected return against environment steps per setting: the mean over seeds of each method
    and config, with a 95% t confidence band (seeds' curves interpolated onto common steps)."""
    settings = sorted({r.setting for r in runs})
    fig, axes = plt.subplots(1, len(settings), figsize=(6 * len(settings), 4), constrained_layout=True, squeeze=False)
    for ax, setting in zip(axes[0], settings):
        for (s, config, method), rs in _groups(runs).items():
            if s != setting or not rs[0].curve:
                continue
            steps = np.array([p[0] for p in rs[0].curve], dtype=float)
            ys = np.array([np.interp(steps, [p[0] for p in r.curve], [p[1] for p in r.curve]) for r in rs if r.curve])
            mean = ys.mean(axis=0)
            label = method if config == "default" else f"{method} ({config})"
            (line,) = ax.plot(steps, mean, label=f"{label}, n={len(ys)}")
            if len(ys) > 1:
                half = stats.t.ppf(0.975, len(ys) - 1) * ys.std(axis=0, ddof=1) / np.sqrt(len(ys))
                ax.fill_between(steps, mean - half, mean + half, color=line.get_color(), alpha=0.2)
        ax.set_title(f"{setting}: learning curves (band: 95% CI over seeds)")
        ax.set_xlabel("environment steps")
        ax.set_ylabel("expected return (deterministic episodes)")
        ax.legend(fontsize=8)
    return fig


def returns_figure(runs: list[TrialRun]) -> Any:
    groups = _groups(runs)
    keys = list(groups)
    fig, ax = plt.subplots(figsize=(max(5, 1.2 * len(keys)), 4), constrained_layout=True)
    for i, k in enumerate(keys):
        x = np.array([r.final_return for r in groups[k]])
        ax.bar(i, x.mean(), yerr=x.std(ddof=1) if len(x) > 1 else 0, capsize=5, alpha=0.6)
        ax.scatter(np.full(len(x), i), x, color="black", s=12, zorder=3)
    ax.set_xticks(range(len(keys)), [m if c == "default" else f"{m}\n{c}" for _, c, m in keys], fontsize=8)
    ax.set_ylabel("final expected return")
    ax.set_title("return per method (bars: mean +- std; dots: seeds)")
    return fig


def weights_figure(runs: list[TrialRun]) -> Any:
    groups = {k: v for k, v in _groups(runs).items() if any(r.weights for r in v)}
    demonstrators = sorted({d for r in runs for d in r.weights})
    fig, ax = plt.subplots(figsize=(max(5, 1.5 * len(demonstrators)), 4), constrained_layout=True)
    width = 0.8 / max(1, len(groups))
    for i, ((_, c, m), rs) in enumerate(groups.items()):
        w = [np.mean([r.weights.get(d, np.nan) for r in rs]) for d in demonstrators]
        ax.bar(np.arange(len(demonstrators)) + i * width, w, width, label=m if c == "default" else f"{m} ({c})")
    ax.set_xticks(np.arange(len(demonstrators)) + width * (len(groups) - 1) / 2, demonstrators)
    ax.set_ylabel("mean weight")
    ax.set_title("weight per demonstrator" if groups else "weight per demonstrator (none recorded)")
    if groups:
        ax.legend(fontsize=8)
    return fig


def build_report(experiment: str | list[str], parent_run_id: str | None = None) -> Report:
    """One experiment (``parent_run_id``: its analysis run, default the latest) or several pooled,
    from MLflow; or, where the arguments are paths, from results files (several are pooled)."""
    names = [experiment] if isinstance(experiment, str) else list(experiment)
    if names and all(is_results_path(n) for n in names):
        if parent_run_id is not None:
            raise UsageError("--run-id names an MLflow analysis run: a results file has none")
        loaded = [load_results(n) for n in names]
        runs = _labelled([r for _, rs in loaded for r in rs])
        sources = "; ".join(
            f"`{n}` (experiment {h['experiment']}, commit {h['git_commit'] or 'unknown'})"
            for n, (h, _) in zip(names, loaded)
        )
        return _report(" + ".join(h["experiment"] for h, _ in loaded), None, f"Results file {sources}", runs)
    if any(is_results_path(n) for n in names):
        raise UsageError("report either experiments from MLflow or results files, not both")
    if isinstance(experiment, str):
        parent, runs = load_runs(experiment, parent_run_id)
    else:
        if parent_run_id is not None and len(experiment) > 1:
            raise UsageError("--run-id names one analysis run: report one experiment with it")
        parent, runs = load_runs(experiment[0], parent_run_id) if len(experiment) == 1 else load_experiments(experiment)
        experiment = " + ".join(experiment)
    return _report(experiment, parent, f"MLflow analysis run `{parent}`", runs)


def _report(experiment: str, parent: str | None, source: str, runs: list[TrialRun]) -> Report:
    episodes = "/".join(sorted({r.params.get("gaifo.eval_episodes", "?") for r in runs}))
    sections = [
        f"# Report: {experiment}",
        "",
        f"{source}; {len(runs)} finished trial runs. Final return: the last "
        f"evaluation ({episodes} deterministic episodes on the imitator, true reward). Welch's t-test over seeds, "
        "Holm-corrected over the comparisons within each setting and config.",
        "",
    ]
    partial = partially_logged(runs)
    if partial:
        sections += [
            f"Logged by only some runs, with one value where logged (runs from before the option "
            f"existed), so not used to group: {', '.join(partial)}.",
            "",
        ]
    sections += [
        "## Returns",
        "",
        returns_table(runs),
        "",
    ]
    pivot = pivot_table(runs)
    if pivot:
        sections += ["## By the swept value", "", pivot]
    sections += [
        f"## {REFERENCE} against the baselines",
        "",
        stats_table(runs),
        "",
        f"## {REFERENCE} against the baselines over the budget",
        "",
        "At each evaluated step, the Welch p-value over seeds of the returns there (what a trial with "
        "that budget would end on). Not corrected over steps: a lone step under 0.05 among many is "
        "expected by chance; a budget is reached when it keeps holding after it.",
        "",
        budget_table(runs),
        "",
        "Mean return per fifth of the budget (each run's evaluations in the block, then over seeds):",
        "",
        block_means_table(runs),
        "",
        "## Mean weight per demonstrator",
        "",
        weights_table(runs),
        "",
        "## Plots",
        "",
        "![learning curves](learning_curves.png)",
        "",
        "![p over the budget](budget.png)",
        "",
        "![returns](returns.png)",
        "",
        "![weights](weights.png)",
        "",
    ]
    figures = {"learning_curves.png": learning_curves(runs), "returns.png": returns_figure(runs)}
    figures["budget.png"] = budget_figure(runs)
    figures["weights.png"] = weights_figure(runs)
    return Report(experiment, parent, "\n".join(sections), figures, runs)


def write_report(report: Report, out_dir: Path) -> list[Path]:
    """report.md and the PNGs into ``out_dir``, and the same files to the parent run's report/."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [out_dir / "report.md"]
    (out_dir / "report.md").write_text(report.markdown)
    for name, fig in report.figures.items():
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        written.append(out_dir / name)
    if report.parent_run_id is not None:
        c = client()
        for path in written:
            c.log_artifact(report.parent_run_id, str(path), "report")
    return written
