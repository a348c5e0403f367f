"""`harness report EXPERIMENT`: a markdown report with the paper-style tables and PNG plots, read
back from MLflow (the sweep's analysis parent run and its trial runs), written to a folder and
logged as artifacts of the parent run under ``report/``. `harness report results/EXPERIMENT` reads
the same from a committed results file (harness.results) instead, without the MLflow store.

Groups: trials are grouped by setting, by "config" (the params that vary across the sweep's trial
runs other than method and seed, e.g. ``weights.sigma=5``) and by method; a group's seeds are its
samples. Statistics are harness.analysis's: mean +- std, IQM with a 95% stratified bootstrap CI,
Welch p-values of the method under test against each baseline in the same setting and config
(Holm-corrected over those comparisons) and the probability of improvement. The method under test
is ours where the trials hold it, else ours-tuned or ours-paper, else the oracle (a power check:
the oracle against uniform weights; harness.analysis.reference_method), or the one ``--reference``
names (the oracle against gail in a sweep that has ours too, say).

Several experiments can be reported together (a sweep and its profiles, e.g. ``walker2d-methods``
and ``walker2d-methods-oracle``): their trial runs are pooled, and the files go to the first
experiment's analysis run.

The budget section reads that method against each baseline along the learning curves: at an evaluated
step t, every trial's evaluation there is what a trial with budget t would have ended on (nothing
in GAIfO depends on the total step count), so the Welch p-value over seeds at t answers "would
this budget have given it > baseline at p < 0.05?" for every budget up to the one run.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from harness import paths, plots
from harness.analysis import (
    MIN_SEEDS_FOR_IQM,
    block_means,
    budget_comparisons,
    compare,
    config_labels,
    curve_unit,
    demonstrators_of,
    describe,
    groups,
    mean_std,
    mean_weight,
    reads,
    reference_method,
    success_rates,
)
from harness.config import param_strings
from harness.errors import UsageError
from harness.results import (
    BEST_RETURN,
    EVAL_RETURN,
    FINAL_RETURN,
    FINAL_SUCCESS,
    ROLE_ANALYSIS,
    TAG_EXTENDS,
    TAG_METHOD,
    TAG_ROLE,
    TAG_SETTING,
    TAG_TRIAL_CONFIG,
    TRAIN_PREFIX,
    TrialRecord,
    ceilings_of,
    load_results,
    mean_weights,
    no_ceiling_sentence,
)
from harness.tracking import client


@dataclass
class Report:
    experiment: str
    parent_run_id: str | None
    markdown: str
    figures: dict[str, Callable[[], Figure]] = field(default_factory=dict)
    """Each plot's file name and what draws it (write_report draws, saves and closes each: a
    report read only for its tables leaves no figure open)."""
    runs: list[TrialRecord] = field(default_factory=list)
    ceilings: dict[str, float] = field(default_factory=dict)
    """Each setting's ceiling as the Returns table shares it (ceilings_for)."""
    unfinished: list[str] = field(default_factory=list)
    """The analysis runs the report read that have not finished ("EXPERIMENT's analysis run is
    RUNNING"), or the results files written before their sweep ended: their sweep is still going
    or was stopped, so the report covers the trials finished so far and is not logged into
    MLflow, where it would stay beside the finished sweep's trials unmarked."""


def _fmt(x: float, digits: int = 2) -> str:
    return "nan" if not math.isfinite(x) else f"{x:.{digits}f}"


def _digits_for(values: Iterable[float]) -> int:
    """Decimals for a row of returns by their size: none from 100 up, one from 10, else two (the
    point mass's returns are under 5)."""
    top = max((abs(float(x)) for x in values if math.isfinite(float(x))), default=0.0)
    return 0 if top >= 100 else 1 if top >= 10 else 2


def load_runs(experiment: str, parent_run_id: str | None = None) -> tuple[str, list[TrialRecord]]:
    """The parent run (the latest analysis run, or ``parent_run_id``) and its finished trial runs."""
    parent_run_id, runs = _load_experiment(experiment, parent_run_id)
    return parent_run_id, _labelled(runs)


def load_experiments(experiments: list[str]) -> tuple[list[str], list[TrialRecord]]:
    """The trial runs of each experiment's latest analysis run, pooled; those parent runs."""
    if not experiments:
        raise UsageError("name at least one experiment")
    parents, runs = [], []
    for name in experiments:
        parent, rs = _load_experiment(name, None)
        parents.append(parent)
        runs += rs
    return parents, _labelled(runs)


def is_results_path(name: str) -> bool:
    """Whether a ``harness report`` argument names a results file (or its folder), not an experiment."""
    return Path(name).exists() or name.endswith(".json") or "/" in name


def partially_logged(runs: list[TrialRecord]) -> list[str]:
    """Params that only some runs logged where those runs' trials read them: runs from before an
    option existed (pooled experiments of different versions)."""
    keys = {k for r in runs for k in r.params}
    return sorted(k for k in keys if any(k not in r.params and reads(r.params, k) for r in runs))


def partially_logged_sentence(runs: list[TrialRecord]) -> str:
    """``partially_logged`` for a reader: a config section of several fields that every run
    lacking it lacks whole (a baseline's section older runs never had) is named once, not field by
    field."""
    partial = partially_logged(runs)
    if not partial:
        return ""
    keys, lacking = {k for r in runs for k in r.params}, set(partial)
    whole = {}
    for section in sorted({k.split(".", 1)[0] for k in partial if "." in k}):
        fields = {k for k in keys if k.startswith(section + ".")}
        if len(fields) > 1 and fields <= lacking:
            whole[section] = len(fields)
    named = [f"{section} (all {n} fields)" for section, n in whole.items()]
    named += [k for k in partial if "." not in k or k.split(".", 1)[0] not in whole]
    return (
        "Logged by only some runs (runs from before the option existed), and taken in the others as "
        "the option's default today (the setting's and the method's, where it has one) to group them: "
        f"{', '.join(named)}."
    )


def _defaults(setting: str, method: str) -> dict[str, str]:
    """A trial config's fields with nothing set but its setting and method, as params: what a
    run from before a field existed is taken to have had ({} for a setting or method no longer
    known)."""
    from harness.config import make_trial_config

    try:
        return param_strings(make_trial_config({"setting": setting, "method": method}).model_dump(mode="json"))
    except UsageError:
        return {}


def extended_sentence(runs: list[TrialRecord]) -> str:
    """Which trials went on from another sweep's (``extends``): its experiments and the steps
    they went on from; "" where none did."""
    sources = [r.extended_from.rsplit("@", 1) for r in runs if r.extended_from]
    if not sources:
        return ""
    experiments = ", ".join(f"`{e}`" for e in sorted({src.split("/", 1)[0] for src, _ in sources}))
    steps = " or ".join(f"{int(s):,}" for s in sorted({int(s) for _, s in sources}))
    return (
        f"{len(sources)} of the {len(runs)} trials went on from the finished trials of {experiments} at {steps} "
        "steps (`extends`); their curves hold those trials' evaluations up to there."
    )


def _labelled(runs: list[TrialRecord]) -> list[TrialRecord]:
    """Each run's config label (what varies besides method and seed, the demonstrations' build
    among it), sorted for the tables. A param that some runs did not log is taken in them as its
    default (``_defaults``); UsageError where two runs are the same trial (setting, config,
    method and seed: one sweep's results pooled with themselves, or two sweeps of the same seeds)."""
    partial = partially_logged(runs)
    defaults: dict[tuple[str, str], dict[str, str]] = {}
    configs = []
    for r in runs:
        config = dict(r.params)
        missing = [k for k in partial if k not in config]
        if missing:
            known = defaults.setdefault((r.setting, r.method), _defaults(r.setting, r.method))
            config.update({k: known[k] for k in missing if k in known})
        configs.append({**config, "demonstrations": r.demonstrations or "unrecorded"})
    for r, label in zip(runs, config_labels(configs)):
        r.config = label
    seen: dict[tuple[str, str, str, int], TrialRecord] = {}
    for r in runs:
        first = seen.setdefault((r.setting, r.config, r.method, r.seed), r)
        if first is not r:
            raise UsageError(
                f"{first.run_id or 'a run'} and {r.run_id or 'another'} are the same trial ({r.setting}, "
                f"{r.config}, {r.method}, seed {r.seed}): pool sweeps of different seeds, or report them apart"
            )
    return sorted(runs, key=lambda r: (r.setting, r.config, r.method, r.seed))


def _trial_params(run: Any) -> dict[str, str]:
    """A trial run's whole config, flattened as its params would be: from its config tag (its
    params hold only what its method reads) in the canonical form a results file holds
    (``algos.trial.canonical_trial``), or its params where it has no tag (older runs)."""
    from algos.trial import canonical_trial

    tagged = run.data.tags.get(TAG_TRIAL_CONFIG)
    if tagged is None:
        return dict(run.data.params)
    return param_strings(canonical_trial(json.loads(tagged)))


def _load_experiment(experiment: str, parent_run_id: str | None) -> tuple[str, list[TrialRecord]]:
    paths.check_tracking_store(reading=True)
    if not paths.has_store():
        raise UsageError(f"no MLflow store under {paths.mlruns_dir()} (no sweep has run here): nothing to report")
    c = client()
    exp = c.get_experiment_by_name(experiment)
    if exp is None:
        raise UsageError(f"no MLflow experiment {experiment!r} in {paths.redacted(c.tracking_uri)}")
    if parent_run_id is None:
        parents = c.search_runs(
            [exp.experiment_id],
            f"tags.{TAG_ROLE} = '{ROLE_ANALYSIS}'",
            order_by=["attributes.start_time DESC"],
            max_results=1,
        )
        if not parents:
            raise UsageError(f"experiment {experiment!r} has no sweep analysis run")
        parent_run_id = parents[0].info.run_id
    children = c.search_runs([exp.experiment_id], f"tags.mlflow.parentRunId = '{parent_run_id}'", max_results=10000)
    runs = []
    for r in children:
        m = r.data.metrics
        if r.info.status != "FINISHED" or FINAL_RETURN not in m:
            continue
        curve = [(h.step, h.value) for h in c.get_metric_history(r.info.run_id, EVAL_RETURN)]
        training = {
            name.removeprefix(TRAIN_PREFIX): sorted(
                (h.step, h.value) for h in c.get_metric_history(r.info.run_id, name)
            )
            for name in m
            if name.startswith(TRAIN_PREFIX)
        }
        runs.append(
            TrialRecord(
                setting=r.data.params.get("setting", r.data.tags.get(TAG_SETTING, "?")),
                method=r.data.params.get("method", r.data.tags.get(TAG_METHOD, "?")),
                seed=int(r.data.params.get("seed", 0)),
                final_return=float(m[FINAL_RETURN]),
                mean_weights=mean_weights(m),
                best_return=float(m.get(BEST_RETURN, m[FINAL_RETURN])),
                curve=sorted(curve),
                params=_trial_params(r),
                run_id=r.info.run_id,
                final_success=float(m[FINAL_SUCCESS]) if FINAL_SUCCESS in m else None,
                training=training,
                extended_from=r.data.tags.get(TAG_EXTENDS, ""),
                demonstrations=r.data.tags.get("demonstrations_sha256", "")[:12],
            )
        )
    if not runs:
        raise UsageError(f"experiment {experiment!r}: the analysis run {parent_run_id} has no finished trial runs")
    return parent_run_id, runs


def ceilings_for(settings: list[str], recorded: list[dict[str, float]]) -> tuple[dict[str, float], str]:
    """Each setting's ceiling, the best return its imitator is known to reach: the one its sweep
    recorded (the first of ``recorded``, one mapping per sweep, that has it), unless the
    imitator's expert as committed now (algos.experts.imitator_ceiling) is higher, which then
    replaces it (an expert trained since the sweep ran); the committed expert where no sweep
    recorded one; and the sentence that says which is which, and names a setting that has
    neither. A scripted imitator's planner (the point mass's) is computed only where no sweep
    recorded it."""
    from algos.experts import imitator_ceiling
    from envs.settings import get_setting
    from harness.expert_training import experts_dir

    def expert_now(setting: str, scripted_too: bool) -> float | None:
        try:
            s = get_setting(setting)
        except KeyError:  # a setting this version does not know
            return None
        if "route" in s.imitator_expert and not scripted_too:
            return None
        return imitator_ceiling(s, experts_dir())

    values: dict[str, float] = {}
    parts, now, missing = [], [], []
    for setting in settings:
        seen = [r[setting] for r in recorded if setting in r]
        if seen:
            values[setting] = seen[0]
            others = sorted({_fmt(x) for x in seen} - {_fmt(seen[0])})
            differ = f", the pooled sweeps also recorded {', '.join(others)}" if others else ""
            raised = expert_now(setting, scripted_too=False)
            if raised is not None and _fmt(raised) != _fmt(max(seen)) and raised > max(seen):
                values[setting] = raised
                lower = ", ".join(sorted({_fmt(x) for x in seen}))
                parts.append(
                    f"{setting} {_fmt(raised)} (the imitator's expert now, above the {lower} its sweep recorded)"
                )
            else:
                parts.append(f"{setting} {_fmt(seen[0])} (recorded by its sweep{differ})")
            continue
        ceiling = expert_now(setting, scripted_too=True)
        if ceiling is None:
            missing.append(setting)
        else:
            values[setting] = ceiling
            now.append(f"{setting} {_fmt(ceiling)}")
    if now:
        parts.append(f"{', '.join(now)} (the imitator's expert as it is now: the sweep recorded none)")
    sentence = (
        "Ceiling, the best return the imitator is known to reach (its own expert; the point mass: its planner): "
        + "; ".join(parts)
        + "."
        if parts
        else ""
    )
    if missing:
        sentence += f"{' ' if sentence else ''}{no_ceiling_sentence(missing)}"
    return values, sentence


def returns_table(runs: list[TrialRecord], ceilings: dict[str, float] | None = None) -> str:
    """Final return per setting, config and method: mean +- std over seeds, the IQM with its 95%
    bootstrap CI where every method has ``MIN_SEEDS_FOR_IQM`` seeds or more, the mean final
    return's share of the setting's ceiling where ``ceilings`` has it, the best evaluation, and
    each seed's final return (seed: return)."""
    by_key = groups(runs)
    ceilings = ceilings or {}
    with_iqm = bool(by_key) and min(len(rs) for rs in by_key.values()) >= MIN_SEEDS_FOR_IQM
    iqm_head, iqm_rule = (" IQM [95% CI] |", "---|") if with_iqm else ("", "")
    share_head, share_rule = (" share of the ceiling |", "---|") if ceilings else ("", "")
    lines = [
        f"| setting | config | method | seeds | final return (mean +- std) |{iqm_head}{share_head} best return (mean) "
        "| final return per seed |",
        f"|---|---|---|---|---|{iqm_rule}{share_rule}---|---|",
    ]
    for (setting, config, method), rs in by_key.items():
        s = describe([r.final_return for r in rs])
        if s.ci is not None:  # one seed has no spread and no CI: say so rather than print +- 0
            ret, ci = f"{_fmt(s.mean)} +- {_fmt(s.std)}", f" [{_fmt(s.ci[0])}, {_fmt(s.ci[1])}]"
        else:
            ret, ci = f"{_fmt(s.mean)} (one seed)", ""
        iqm_cell = f" {_fmt(s.iqm)}{ci} |" if with_iqm else ""
        share_cell = ""
        if ceilings:
            c = ceilings.get(setting)
            share_cell = f" {100 * s.mean / c:.0f}% |" if c else " - |"
        digits = _digits_for(r.final_return for r in rs)
        per_seed = ", ".join(f"{r.seed}: {_fmt(r.final_return, digits)}" for r in sorted(rs, key=lambda r: r.seed))
        lines.append(
            f"| {setting} | {config} | {method} | {s.n} | {ret} |{iqm_cell}{share_cell} "
            f"{_fmt(float(np.mean([r.best_return for r in rs])))} | {per_seed} |"
        )
    if not with_iqm:
        lines += ["", f"IQM and its bootstrap CI are left out under {MIN_SEEDS_FOR_IQM} seeds a method."]
    return "\n".join(lines)


def success_table(runs: list[TrialRecord], reference: str | None = None) -> str | None:
    """Where the imitator defines success (the robot arm): the final success rate per method, and
    the reference method against each baseline on it (Welch over seeds, Holm within the setting
    and config)."""
    reference = reference or reference_method(runs)
    lines = [
        f"| setting | config | method | seeds | final success rate (mean +- std) | {reference} vs it: Welch p (Holm) |",
        "|---|---|---|---|---|---|",
    ]
    by_key = groups(runs)
    if not success_rates(runs):
        return None
    for setting, config in sorted({(s, c) for s, c, _ in by_key}):
        rates = success_rates([r for (s, c, _), rs in by_key.items() if (s, c) == (setting, config) for r in rs])
        ref = rates.get(reference)
        cmp = compare(ref, {m: y for m, y in rates.items() if m != reference}) if ref else {}
        for method, x in sorted(rates.items()):
            mean, std = mean_std(x)
            p = f"{cmp[method].p:.3g} ({cmp[method].p_holm:.3g})" if method in cmp else "-"
            lines.append(f"| {setting} | {config} | {method} | {len(x)} | {mean:.2f} +- {std:.2f} | {p} |")
    return "\n".join(lines)


def stats_table(runs: list[TrialRecord], reference: str | None = None) -> str:
    """The reference method (ours, or the oracle in a power check) against each baseline in the
    same setting and config."""
    reference = reference or reference_method(runs)
    by_key = groups(runs)
    lines = [
        f"| setting | config | {reference} vs | Welch p | Holm-corrected p | P({reference} > other) |",
        "|---|---|---|---|---|---|",
    ]
    for setting, config in sorted({(s, c) for s, c, _ in by_key}):
        ref = by_key.get((setting, config, reference))
        if not ref:
            continue
        others = {
            m: [r.final_return for r in rs]
            for (s, c, m), rs in by_key.items()
            if (s, c) == (setting, config) and m != reference
        }
        for method, cmp in compare([r.final_return for r in ref], others).items():
            poi = _fmt(cmp.prob_improvement) if np.isfinite(cmp.prob_improvement) else "-"
            mine, theirs = [r.final_return for r in ref], others[method]
            if np.isfinite(cmp.p):
                cells = f"{cmp.p:.3g} | {cmp.p_holm:.3g} | {poi}"
            elif min(len(ref), len(theirs)) < 2:  # Welch's test needs 2 seeds a method
                cells = f"none ({len(ref)} and {len(theirs)} seeds) | - | {poi}"
            elif np.all(np.isfinite(mine + theirs)) and len(set(mine)) == len(set(theirs)) == 1:
                d = _digits_for([mine[0], theirs[0]])
                relation = (
                    "the same value" if mine[0] == theirs[0] else f"{_fmt(mine[0], d)} against {_fmt(theirs[0], d)}"
                )
                cells = f"none (no spread to test: every seed of each ends at {relation}) | - | {poi}"
            else:  # a return is nan
                cells = f"none (a final return is nan) | - | {poi}"
            lines.append(f"| {setting} | {config} | {method} | {cells} |")
    return (
        "\n".join(lines) if len(lines) > 2 else f"(no comparison: the sweep has no `{reference}` trials or no baseline)"
    )


def budget_table(runs: list[TrialRecord], rows: int = 8, reference: str | None = None) -> str:
    """Per baseline: the first evaluated budget at which the reference method is above it at
    p < 0.05, how often that holds at the later evaluations, the budget from which it holds at
    every one of them to the end, and how many evaluated budgets the seeds share (the steps every
    seed of both evaluated); then mean returns and p at evenly spaced budgets."""
    reference = reference or reference_method(runs)
    comparisons = budget_comparisons(runs, reference)
    if not comparisons:
        return (
            f"(no comparison along the curves: the sweep needs `{reference}` and a baseline with 2+ seeds each, "
            "whose curves count the same steps)"
        )
    lines = [
        f"| setting | config | {reference} vs | first budget with {reference} above it at p < 0.05 | "
        "evaluations from there on where it holds | from which it holds at every later one | evaluations compared |",
        "|---|---|---|---|---|---|---|",
    ]
    for b in comparisons:
        sig = b.significant()
        if sig.any():
            first = int(np.argmax(sig))
            first_cell, later = f"{b.steps[first]:,}", f"{int(sig[first:].sum())} of {len(sig) - first}"
        else:
            first_cell, later = f"none up to {b.steps[-1]:,}", "-"
        misses = np.flatnonzero(~sig)
        if not sig[-1]:
            held = "not at the last"
        else:
            held = f"{b.steps[misses[-1] + 1 if len(misses) else 0]:,}"
        lines.append(f"| {b.setting} | {b.config} | {b.baseline} | {first_cell} | {later} | {held} | {len(b.steps)} |")
    lines += [
        "",
        "| setting | config | " + f"{reference} vs | budget | mean {reference} | mean other | Welch p |",
        "|---|---|---|---|---|---|---|",
    ]
    for b in comparisons:
        idx = sorted(set(np.linspace(0, len(b.steps) - 1, min(rows, len(b.steps))).round().astype(int)))
        for i in idx:
            lines.append(
                f"| {b.setting} | {b.config} | {b.baseline} | {b.steps[i]:,} | {_fmt(float(b.ref[:, i].mean()))} | "
                f"{_fmt(float(b.other[:, i].mean()))} | {b.p[i]:.3g} |"
            )
    return "\n".join(lines)


def block_means_table(runs: list[TrialRecord], blocks: int = 5) -> str:
    """Per method: the mean return over each of ``blocks`` equal blocks of the budget
    (harness.analysis.block_means)."""
    lines = [
        "| setting | config | method | seeds | blocks | mean return per block |",
        "|---|---|---|---|---|---|",
    ]
    for (setting, config, method), rs in groups(runs).items():
        found = block_means(rs, blocks)
        if found is None:  # a run without evaluations after step 0
            continue
        end, means = found
        digits = _digits_for(means)
        cells = " / ".join(_fmt(float(x), digits) if np.isfinite(x) else "-" for x in means)
        lines.append(
            f"| {setting} | {config} | {method} | {len(rs)} | {blocks} x {end / blocks:,.0f} {curve_unit(rs[0])} | {cells} |"
        )
    return "\n".join(lines)


def weights_table(runs: list[TrialRecord]) -> str:
    demonstrators = demonstrators_of(runs)
    if not demonstrators:
        return "(no weights recorded)"
    lines = [
        "| setting | config | method | " + " | ".join(f"w({d})" for d in demonstrators) + " |",
        "|---|---|---|" + "---|" * len(demonstrators),
    ]
    for (setting, config, method), rs in groups(runs).items():
        cells = [_fmt(mean_weight(rs, d), 3) for d in demonstrators]
        lines.append(f"| {setting} | {config} | {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def pivot_table(runs: list[TrialRecord]) -> str | None:
    """With exactly one varying config param (e.g. demo_percentage, as the paper's Table 2):
    methods as rows, its values as columns, mean +- std of the final return."""
    if any(r.config == "default" or "," in r.config for r in runs):
        return None  # nothing varies, or more than one thing does
    keys = {r.config.split("=")[0] for r in runs}
    if len(keys) != 1:
        return None
    (key,) = keys

    def value(r: TrialRecord) -> str:
        return r.config.split("=", 1)[1]

    values = sorted({value(r) for r in runs}, key=lambda v: (_num(v), v))
    lines = []
    for setting in sorted({r.setting for r in runs}):
        lines += [f"{setting}, final return by {key}:", ""]
        lines += ["| method | " + " | ".join(values) + " |", "|---|" + "---|" * len(values)]
        for method in sorted({r.method for r in runs if r.setting == setting}):
            cells = []
            for v in values:
                x = [r.final_return for r in runs if (r.setting, r.method, value(r)) == (setting, method, v)]
                if len(x) > 1:
                    mean, std = mean_std(x)
                    cells.append(f"{_fmt(mean)} +- {_fmt(std)}")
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


def build_report(experiment: str | list[str], parent_run_id: str | None = None, reference: str | None = None) -> Report:
    """One experiment (``parent_run_id``: its analysis run, default the latest) or several pooled,
    from MLflow; or, where the arguments are paths, from results files (several are pooled).
    ``reference``: the method compared with every other (default: ``reference_method``'s)."""
    names = [experiment] if isinstance(experiment, str) else list(experiment)
    if names and all(is_results_path(n) for n in names):
        if parent_run_id is not None:
            raise UsageError("--run-id names an MLflow analysis run: a results file has none")
        loaded = [load_results(n) for n in names]  # (header, records) per file
        runs = _labelled([r for _, rs in loaded for r in rs])
        sources = "; ".join(
            f"`{n}` (experiment {h['experiment']}, commit {h['git_commit'] or 'unknown'})"
            for n, (h, _) in zip(names, loaded)
        )
        experiments = " + ".join(h["experiment"] for h, _ in loaded)
        recorded = [h["ceilings"] for h, _ in loaded]
        unfinished = [
            f"`{n}` was written before its sweep ended" for n, (h, _) in zip(names, loaded) if not h["complete"]
        ]
        return _report(experiments, None, f"Results file {sources}", runs, reference, unfinished, recorded)
    if any(is_results_path(n) for n in names):
        raise UsageError("report either experiments from MLflow or results files, not both")
    if parent_run_id is not None and len(names) > 1:
        raise UsageError("--run-id names one analysis run: report one experiment with it")
    if len(names) == 1:
        parent, runs = load_runs(names[0], parent_run_id)
        parents = [parent]
    else:
        parents, runs = load_experiments(names)
        parent = parents[0]
    c = client()
    analysis = [c.get_run(p) for p in parents]
    unfinished = [
        f"{n}'s analysis run is {a.info.status}" for n, a in zip(names, analysis) if a.info.status != "FINISHED"
    ]
    recorded = [ceilings_of(a.data.metrics) for a in analysis]
    source = f"MLflow analysis run `{parent}`"
    return _report(" + ".join(names), parent, source, runs, reference, unfinished, recorded)


def _report(
    experiment: str,
    parent: str | None,
    source: str,
    runs: list[TrialRecord],
    reference: str | None = None,
    unfinished: list[str] | None = None,
    recorded: list[dict[str, float]] | None = None,
) -> Report:
    """``unfinished``: the analysis runs read that have not finished (Report.unfinished);
    ``recorded``: the ceilings each sweep recorded (ceilings_for)."""
    if reference is not None and reference not in {r.method for r in runs}:
        methods = ", ".join(sorted({r.method for r in runs}))
        raise UsageError(f"--reference {reference}: the report's trials have no {reference} runs (they have {methods})")
    episodes = "/".join(sorted({r.params.get("gaifo.eval_episodes", "?") for r in runs}))
    sections = [
        f"# Report: {experiment}",
        "",
        f"{source}; {len(runs)} finished trial runs. Final return: the last "
        f"evaluation ({episodes} deterministic episodes on the imitator, true reward). Welch's t-test over seeds, "
        "Holm-corrected over the comparisons within each setting and config.",
        "",
    ]
    if unfinished:
        sections += [
            f"The sweep has not finished ({'; '.join(unfinished)}): this report covers the trials finished so far.",
            "",
        ]
    partial = partially_logged_sentence(runs)
    if partial:
        sections += [partial, ""]
    extended = extended_sentence(runs)
    if extended:
        sections += [extended, ""]
    ceilings, ceiling_sentence = ceilings_for(sorted({r.setting for r in runs}), recorded or [])
    sections += ["## Returns", "", returns_table(runs, ceilings), ""]
    if ceiling_sentence:
        sections += [ceiling_sentence, ""]
    success = success_table(runs, reference)
    if success:
        sections += [
            "## Success rate",
            "",
            "The share of the last evaluation's episodes that reached the goal.",
            "",
            success,
            "",
        ]
    pivot = pivot_table(runs)
    if pivot:
        sections += ["## By the swept value", "", pivot]
    reference = reference or reference_method(runs)
    decaying = any(float(r.params.get("gaifo.step_decay", 0) or 0) > 0 for r in runs)
    caveat = (
        " These trials' step size decays with their budget (`gaifo.step_decay`), so a shorter trial would "
        "not have followed their curve: only the last step is a budget a trial ends on."
        if decaying
        else ""
    )
    sections += [
        f"## {reference} against the baselines",
        "",
        stats_table(runs, reference),
        "",
        f"## {reference} against the baselines over the budget",
        "",
        "At each evaluated step, the Welch p-value over seeds of the returns there (what a trial with "
        "that budget would end on). Not corrected over steps nor over the baselines (the final returns' "
        "table above is, by Holm): a lone step under 0.05 among many is expected by chance; a budget is "
        "reached where it holds at every later step (the first table's column 'from which it holds at "
        f"every later one'), counted over the steps every seed of both evaluated.{caveat}",
        "",
        budget_table(runs, reference=reference),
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
    figures: dict[str, Callable[[], Figure]] = {
        "learning_curves.png": lambda: plots.learning_curves(runs),
        "returns.png": lambda: plots.returns_figure(runs),
        "budget.png": lambda: plots.budget_figure(runs, reference),
        "weights.png": lambda: plots.weights_figure(runs),
    }
    if any(r.training for r in runs):
        traced = sum(bool(r.training) for r in runs)
        sections += [
            "## The discriminator",
            "",
            f"Stage 2's discriminator beside the return, for the {traced} of {len(runs)} trials that logged it "
            "(each evaluation: the means since the previous one).",
            "",
            "![the discriminator](discriminator.png)",
            "",
        ]
        figures["discriminator.png"] = lambda: plots.discriminator_figure(runs)
    return Report(experiment, parent, "\n".join(sections), figures, runs, ceilings, unfinished or [])


def write_report(report: Report, out_dir: Path) -> list[Path]:
    """report.md and the PNGs into ``out_dir``, and the same files to the parent run's report/."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [out_dir / "report.md"]
    (out_dir / "report.md").write_text(report.markdown)
    for name, draw in report.figures.items():
        fig = draw()
        fig.savefig(out_dir / name, dpi=110)
        plots.close(fig)
        written.append(out_dir / name)
    if report.parent_run_id is not None and not report.unfinished:
        c = client()
        for path in written:
            c.log_artifact(report.parent_run_id, str(path), "report")
    return written
