"""The results contract: the names a trial's results go by, the record every table is made from,
and the small committed results files.

A trial reports flat dicts to Ray Tune (each evaluation, then one final result); the MLflow
logger, the sweep's analysis, ``harness train --json``, the results files and ``harness report``
all read them through the names and functions here, so a metric is spelled in one place.

``results/<experiment>/trials.json`` is written when a sweep ends: per finished trial its config,
final and best return (and success rate, where the imitator defines success), learning curve,
stage 2's training diagnostics over steps where it logged any, and mean weight per demonstrator,
with the git commit and
the content hash of every demonstrator's demonstrations the sweep ran on, each setting's ceiling
when it ran, and the analysis table. No policies and no demonstrations.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from harness import paths

# Metrics: what a trial reports, and the names MLflow shows.
EVAL_RETURN = "eval/return"
"""Expected return of one evaluation (deterministic episodes, true reward), against ENV_STEPS."""
FINAL_RETURN = "eval/final_return"
"""The last evaluation's return: in the final result only (its presence marks a finished trial)."""
BEST_RETURN = "eval/best_return"
EVAL_SUCCESS = "eval/success_rate"
"""Share of an evaluation's episodes that succeeded, where the imitator defines success (the robot
arm: the goal reached); absent elsewhere."""
FINAL_SUCCESS = "eval/final_success_rate"
"""The last evaluation's success rate, in the final result, where the imitator defines success."""
ENV_STEPS = "env_steps"
"""Stage 2's steps so far (GAIfO's environment steps, the goal VAE's training iterations): the
step of every metric, the scheduler's time."""
FMDP_TRAINED = "feasibility/fmdp_trained"
FMDP_CACHED = "feasibility/fmdp_cached"
TRAIN_PREFIX = "train/"
"""Stage 2's training diagnostics at each evaluation, averaged since the previous one: GAIfO's
discriminator (``train/disc_loss``, ``train/disc_accuracy``, ``train/reward_generator``, ...;
algos.gaifo.WeightedGaifo.training_diagnostics)."""
METRIC_PREFIXES = ("eval/", "feasibility/", TRAIN_PREFIX)
"""Keys of a result that are logged as MLflow metrics; the others are the fields below."""

# Fields of a result that are not metrics.
DETAIL = "weights_json"
"""The final result's detail as a JSON string: weights and D per demonstration, stage 1's cache
keys and example rollouts, the acquisition, the learning curve and the commit of the code that
finished the trial."""
RESUMED_CURVE = "resumed_curve"
"""A resumed trial's first result: the evaluations its checkpoint holds (JSON [[step, return]])."""
DONE = "done"
"""True in the final result."""
REPLAYED = "replayed"
"""True when a finished trial's final result is reported again from its done marker."""

# MLflow tags.
TAG_ROLE = "role"
ROLE_ANALYSIS = "analysis"
"""The sweep's parent run, which holds the analysis."""
TAG_TRIAL_ID = "trial_id"
TAG_TRIAL_KEY = "trial_key"
"""The trial's config hash (harness.trial.trial_key): what finds its run again when resumed."""
TAG_SETTING = "setting"
TAG_METHOD = "method"
TAG_CONFIG = "config"
"""What varies in the sweep besides method and seed (harness.analysis.config_labels)."""
TAG_RESUMED_AT = "resumed_at_step"
TAG_EXTENDS = "extends"
"""A sweep with ``extends`` (harness.config.SweepSpec): on its analysis run, the experiments it
extends; on a trial's run, the trial it went on from, as ``EXPERIMENT/TRIAL_KEY@STEPS``."""
TAG_CARRIED = "carried_from_results"
"""On the analysis run of a sweep resumed from its results file (no Tune state of it where it
resumed): how many finished trials it took from the file, and the analysis run that wrote them."""
TAG_TRIAL_CONFIG = "trial_config"
"""The trial's whole config as compact JSON (its params hold only the fields its method reads)."""


def ceiling_key(setting: str) -> str:
    """The analysis run's metric of a setting's ceiling (algos.experts.imitator_ceiling) when the
    sweep ran."""
    return f"summary/{setting}/imitator_expert_return"


def ceilings_of(metrics: Mapping[str, float]) -> dict[str, float]:
    """The ceilings an analysis run's metrics record, by setting."""
    head, tail = ceiling_key("|").split("|")
    return {k[len(head) : -len(tail)]: float(v) for k, v in metrics.items() if k.startswith(head) and k.endswith(tail)}


def ceiling_sentence(setting: str, ceiling: float) -> str:
    """The analysis table's line of a setting's ceiling (parsed back by ``ceilings_in_table``)."""
    return f"Ceiling on {setting}: the imitator's own expert (the point mass: its planner) returns {ceiling:.2f}."


def no_ceiling_sentence(settings: list[str]) -> str:
    """The line naming the settings without a ceiling (no imitator's expert in the experts folder)."""
    return (
        f"No ceiling for {', '.join(settings)}: the experts folder holds no imitator's expert for "
        f"{'it' if len(settings) == 1 else 'them'} (HARNESS_HOME moves that folder too)."
    )


_CEILING_LINE = re.compile(r"^Ceiling on (\S+): .* returns (-?[0-9.]+)\.$", re.MULTILINE)


def ceilings_in_table(table: str) -> dict[str, float]:
    """The ceilings an analysis table's ``ceiling_sentence`` lines record (results files written
    before they were kept as a field), by setting."""
    return {m.group(1): float(m.group(2)) for m in _CEILING_LINE.finditer(table)}


def mean_weight_key(demonstrator: str) -> str:
    """The metric of a demonstrator's mean weight."""
    return f"feasibility/{demonstrator}/mean_weight"


def acquired_key(demonstrator: str) -> str:
    """The metric of how many of a demonstrator's demonstrations the acquisition acquired."""
    return f"feasibility/{demonstrator}/acquired"


def mean_weights(metrics: Mapping[str, Any]) -> dict[str, float]:
    """Every demonstrator's mean weight in a result or an MLflow run's metrics."""
    return {
        k.split("/")[1]: float(v)
        for k, v in metrics.items()
        if k.startswith("feasibility/") and k.endswith("/mean_weight")
    }


@dataclass(frozen=True)
class TrialResult:
    """A trial's final result, typed (``from_metrics`` of what it reported)."""

    final_return: float
    best_return: float
    env_steps: int
    mean_weights: dict[str, float]
    detail: dict[str, Any]
    """The DETAIL field decoded: ``curve`` ([[step, return]]), ``weights``, ``distances``, ..."""
    final_success: float | None = None
    """The last evaluation's success rate; None where the imitator defines no success."""

    @property
    def curve(self) -> list[list[float]]:
        return list(self.detail.get("curve") or [])

    @property
    def training(self) -> dict[str, list[list[float]]]:
        """Stage 2's diagnostics over training: name (without TRAIN_PREFIX) -> [[step, value]]."""
        return dict(self.detail.get("training") or {})

    @classmethod
    def from_metrics(cls, m: Mapping[str, Any]) -> TrialResult:
        return cls(
            float(m[FINAL_RETURN]),
            float(m.get(BEST_RETURN, m[FINAL_RETURN])),
            int(m.get(ENV_STEPS, 0)),
            mean_weights(m),
            json.loads(m.get(DETAIL) or "{}"),
            float(m[FINAL_SUCCESS]) if m.get(FINAL_SUCCESS) is not None else None,
        )


def training_columns(history: Sequence[tuple[int, Mapping[str, float]]]) -> dict[str, list[list[float]]]:
    """(step, diagnostics) at each evaluation as one [[step, value]] series per diagnostic, the
    form of MLflow's metric histories, the trial's detail and the results files."""
    out: dict[str, list[list[float]]] = {}
    for steps, values in history:
        for name, value in values.items():
            out.setdefault(name, []).append([int(steps), float(value)])
    return out


def is_final(m: Mapping[str, Any] | None) -> bool:
    """Whether a result (or an MLflow run's metrics) is a finished trial's."""
    return m is not None and FINAL_RETURN in m


@dataclass
class TrialRecord:
    """One finished trial as every table and statistic sees it: from a sweep's final results,
    from MLflow runs or from a results file (the one record type of harness.analysis and
    harness.report)."""

    setting: str
    method: str
    seed: int
    final_return: float
    mean_weights: dict[str, float] = field(default_factory=dict)
    config: str = "default"
    """What varies besides method and seed (harness.analysis.config_labels), e.g. ``weights.sigma=5``."""
    best_return: float = float("nan")
    curve: list[tuple[int, float]] = field(default_factory=list)
    params: dict[str, str] = field(default_factory=dict)
    """The flattened trial config as strings (MLflow params)."""
    run_id: str = ""
    final_success: float | None = None
    """The last evaluation's success rate, where the imitator defines success."""
    training: dict[str, list[tuple[int, float]]] = field(default_factory=dict)
    """Stage 2's diagnostics against its steps, by name without TRAIN_PREFIX (GAIfO's
    discriminator: ``disc_accuracy``, ...); empty where the trial logged none."""
    extended_from: str = ""
    """Where its sweep ``extends`` another: the finished trial it went on from, as
    ``EXPERIMENT/TRIAL_KEY@STEPS`` (the TAG_EXTENDS tag of its run)."""
    demonstrations: str = ""
    """The build of the demonstrations it imitated (harness.provenance.build_id; the prefix of
    its run's ``demonstrations_sha256`` tag); empty where that was not recorded."""


def record_summary(r: TrialRecord) -> dict[str, Any]:
    """A record as plain JSON values (``--json`` of ``harness sweep`` and ``harness report``):
    what the tables show of one trial, without its params and curve."""
    out: dict[str, Any] = {
        "setting": r.setting,
        "method": r.method,
        "seed": r.seed,
        "config": r.config,
        "final_return": r.final_return,
        "best_return": r.best_return if math.isfinite(r.best_return) else None,
        "mean_weights": r.mean_weights,
    }
    if r.final_success is not None:
        out["final_success"] = r.final_success
    if r.run_id:
        out["run_id"] = r.run_id
    return out


def finite(metrics: Mapping[str, float]) -> dict[str, float]:
    """The metrics with a finite value (a p-value of one seed is NaN: JSON has no NaN)."""
    return {k: float(v) for k, v in metrics.items() if math.isfinite(v)}


def record_from_result(trial: Mapping[str, Any], m: Mapping[str, Any], config: str = "default") -> TrialRecord:
    """The record of a trial (its config dict) from its final result."""
    r = TrialResult.from_metrics(m)
    return _record(
        trial,
        r.final_return,
        r.best_return,
        r.mean_weights,
        r.curve,
        config,
        final_success=r.final_success,
        training=r.training,
    )


def _record(
    trial: Mapping[str, Any],
    final_return: float,
    best_return: float,
    mean_weights: Mapping[str, float],
    curve: Sequence[Sequence[float]],
    config: str = "default",
    run_id: str = "",
    final_success: float | None = None,
    training: Mapping[str, Sequence[Sequence[float]]] | None = None,
    extended_from: Mapping[str, Any] | None = None,
) -> TrialRecord:
    from harness.config import param_strings

    return TrialRecord(
        str(trial["setting"]),
        str(trial["method"]),
        int(trial["seed"]),
        float(final_return),
        {k: float(v) for k, v in mean_weights.items()},
        config,
        float(best_return),
        sorted((int(s), float(x)) for s, x in curve),
        param_strings(dict(trial)),
        run_id,
        None if final_success is None else float(final_success),
        {name: sorted((int(s), float(x)) for s, x in series) for name, series in (training or {}).items()},
        extension_tag(extended_from) if extended_from else "",
    )


def extension_tag(source: Mapping[str, Any]) -> str:
    """A trial's source under ``extends`` (harness.sweep.Extension.record) as its run's tag."""
    return f"{source['experiment']}/{source['trial']}@{source['steps']}"


def results_dir(experiment: str) -> Path:
    return paths.ROOT / "results" / experiment


def results_file(experiment: str) -> Path:
    """``results/<experiment>/trials.json``, the sweep's results file."""
    return results_dir(experiment) / "trials.json"


def trial_entry(trial: Mapping[str, Any], metrics: Mapping[str, Any]) -> dict[str, Any]:
    """One finished trial as a results file holds it: ``trial`` its config (``canonical_trial``: a
    field added later only where it is away from its earlier behaviour), ``metrics`` its final
    result; ``git_commit``, where the result has it, the commit of the code that finished the
    trial (a sweep resumed with another version holds trials of both, the file's header names
    the last)."""
    from algos.trial import canonical_trial

    r = TrialResult.from_metrics(metrics)
    commit = r.detail.get("git_commit")
    return {
        "trial": canonical_trial(trial),
        **({"git_commit": commit} if commit else {}),
        "final_return": r.final_return,
        "best_return": r.best_return,
        "mean_weights": r.mean_weights,
        "curve": r.detail.get("curve"),
        **({} if r.final_success is None else {"final_success": r.final_success}),
        **({"training": r.training} if r.training else {}),
    }


def write_sweep_results(
    experiment: str,
    description: str,
    finished: Sequence[tuple[Mapping[str, Any], Mapping[str, Any]]],
    table: str,
    provenance: Mapping[str, Any],
    ceilings: Mapping[str, float] | None = None,
    complete: bool = True,
    analysis_run: str | None = None,
) -> Path:
    """``finished``: (trial config, final result) of every finished trial; ``provenance``: the
    sweep's (harness.provenance: commit, demonstrations); ``ceilings``: each setting's ceiling
    where it has one; ``complete`` False: written before the sweep ended, with the trials finished
    so far (``harness sweep --results`` rewrites the file as each trial finishes, then once more
    at the end); ``analysis_run``: the sweep's MLflow analysis run, which a resumed sweep keeps.
    Returns the file."""
    entries = [trial_entry(trial, m) for trial, m in finished]
    return write_results_file(experiment, description, entries, table, provenance, ceilings, complete, analysis_run)


def write_results_file(
    experiment: str,
    description: str,
    entries: Sequence[Mapping[str, Any]],
    table: str,
    provenance: Mapping[str, Any],
    ceilings: Mapping[str, float] | None = None,
    complete: bool = True,
    analysis_run: str | None = None,
) -> Path:
    """``write_sweep_results`` of trials already in the file's form (``trial_entry``)."""
    demonstrations: dict[str, dict[str, dict[str, Any]]] = dict(provenance.get("demonstrations") or {})
    out = results_file(experiment)
    out.parent.mkdir(parents=True, exist_ok=True)
    body = {
        "experiment": experiment,
        "description": description,
        "git_commit": provenance.get("git_commit"),
        "demonstrations": {
            name: {d: summary["sha256"] for d, summary in demos.items()} for name, demos in demonstrations.items()
        },
        "ceilings": dict(ceilings or {}),
        "complete": complete,
        **({} if analysis_run is None else {"analysis_run": analysis_run}),
        "trials": sorted(entries, key=lambda t: (t["trial"]["method"], t["trial"]["seed"])),
        "table": table,
    }
    tmp = out.with_name(".trials.json.tmp")
    tmp.write_text(json.dumps(body, indent=1))
    tmp.replace(out)
    return out


def unfinished_entries(experiment: str, analysis_run: str) -> list[dict[str, Any]]:
    """The trials of ``experiment``'s results file if the sweep of ``analysis_run`` wrote it
    before it ended (the same sweep, resumed, goes on from them), else none (a new sweep of the
    experiment replaces the file)."""
    body = _unfinished_file(experiment)
    if body is None or body.get("analysis_run") != analysis_run:
        return []
    return _file_trials(body)


def _unfinished_file(experiment: str) -> dict[str, Any] | None:
    """``experiment``'s results file if a sweep wrote it before it ended, else None."""
    try:
        body = json.loads(results_file(experiment).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if not isinstance(body, dict) or body.get("experiment") != experiment or body.get("complete", True):
        return None
    return body


def _file_trials(body: Mapping[str, Any]) -> list[dict[str, Any]]:
    return [t for t in body.get("trials") or [] if isinstance(t, dict) and "trial" in t]


def record_from_entry(entry: Mapping[str, Any], config: str = "default", run_id: str = "") -> TrialRecord:
    """The record of a trial as a results file holds it (``trial_entry``)."""
    return _record(
        entry["trial"],
        entry["final_return"],
        entry["best_return"],
        entry["mean_weights"],
        entry.get("curve") or [],
        config,
        run_id=run_id,
        final_success=entry.get("final_success"),
        training=entry.get("training"),
        extended_from=entry.get("extended_from"),
    )


def carried_entries(experiment: str) -> tuple[dict[str, Any], list[dict[str, Any]]] | None:
    """The header and trials of ``experiment``'s results file if a sweep wrote it before it
    ended (``complete`` false), each trial with its commit (the header's where the trial has
    none); None where there is no such file. What a sweep resumed without Tune's state of it
    keeps (harness.sweep.run_sweep)."""
    body = _unfinished_file(experiment)
    if body is None:
        return None
    commit = body.get("git_commit")
    return body, [{**t, "git_commit": t.get("git_commit") or commit} if commit else t for t in _file_trials(body)]


def load_results(path: str | Path) -> tuple[dict[str, Any], list[TrialRecord]]:
    """The header (experiment, description, git commit, demonstration hashes, ceilings: from the
    analysis table in a file written before they were a field; complete: whether its sweep had
    ended) and the trials of a
    ``results/<experiment>/trials.json``, or of the folder holding it, as records with the params
    the MLflow runs carry (the flattened config, as strings). UsageError if it is not one."""
    from harness.errors import UsageError
    from harness.provenance import build_id, demonstrations_key

    path = Path(path)
    file = path / "trials.json" if path.is_dir() else path
    if not file.is_file():
        raise UsageError(f"no results file {file}")
    try:
        body = json.loads(file.read_text())
        header = {k: body[k] for k in ("experiment", "description", "git_commit", "demonstrations")}
        ceilings = body["ceilings"] if "ceilings" in body else ceilings_in_table(body.get("table") or "")
        header["ceilings"] = {str(k): float(v) for k, v in ceilings.items()}
        header["complete"] = bool(body.get("complete", True))  # files from before the field: at the end
        records = [
            record_from_entry(t, run_id=f"{body['experiment']}/{t['trial']['method']}-seed{t['trial']['seed']}")
            for t in body["trials"]
        ]
        for r in records:
            digests = header["demonstrations"].get(demonstrations_key(r.setting, int(r.params.get("demo_draw", 0))))
            r.demonstrations = build_id(digests) if digests else ""
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise UsageError(f"{file} is not a results file of harness sweep --results ({exc})") from None
    if not records:
        raise UsageError(f"{file} holds no trials")
    return header, records
