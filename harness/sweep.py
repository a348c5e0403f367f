"""A sweep: the spec's grid as Ray Tune trials, logged to MLflow from the driver, then analysed."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import ray
from filelock import FileLock, Timeout
from pydantic import BaseModel
from ray import tune

from algos.pipeline import builds_own_demonstrations, demonstration_path, load_demonstrations
from algos.trial import METHODS, TrialConfig, canonical_trial
from envs import get_setting
from harness import console, paths
from harness.analysis import config_labels, mean_curves, summarise
from harness.config import Resources, SweepSpec, flatten, resolve_trial
from harness.errors import SweepStopped, UsageError
from harness.localray import init_local
from harness.plots import summary_figure
from harness.provenance import dataset_summary, demonstrations_key, git_commit, provenance_tags
from harness.results import (
    DETAIL,
    ENV_STEPS,
    EVAL_RETURN,
    FINAL_RETURN,
    TAG_CARRIED,
    TAG_EXTENDS,
    TrialRecord,
    carried_entries,
    ceiling_key,
    ceiling_sentence,
    is_final,
    no_ceiling_sentence,
    record_from_entry,
    record_from_result,
    results_file,
    trial_entry,
    unfinished_entries,
    write_results_file,
)
from harness.tracking import (
    MlflowTrialLogger,
    client,
    ensure_experiment,
    log_analysis,
    log_feasibility_figures,
    log_final_checkpoints,
    start_parent_run,
)
from harness.trial import FINAL_CHECKPOINT, trial_key, tune_trainable

LOCAL_CPUS = 2
PROGRESS_EVERY = 10.0
"""Seconds between the sweep's progress lines (harness.console.SweepProgress)."""


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """A UsageError where ``address`` is none of the forms ``ray.init`` takes (``host:port``,
    ``ray://host:port``, ``auto``, ``local``), or accepts no connection: Ray itself would retry
    for minutes before failing."""
    from urllib.parse import urlsplit

    if address in ("auto", "local"):  # Ray's own lookup, a new local Ray
        return
    forms = "host:port, ray://host:port, auto or local"
    parts = urlsplit(address if "://" in address else f"ray://{address}")
    if parts.scheme != "ray":
        raise UsageError(f"Ray address {address!r} has the scheme {parts.scheme!r}; give {forms}")
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        raise UsageError(f"Ray address {address!r} is not host:port") from None
    if host is None or port is None:
        raise UsageError(f"Ray address {address!r} is not host:port; give {forms}")
    why = paths.connect_error(host, port, timeout)
    if why is not None:
        raise UsageError(f"cannot reach the Ray cluster at {address}: {why}")


def init_ray(address: str | None) -> bool:
    """Join ``address`` (or the cluster of ``ray job submit``), else start a local 2-CPU Ray.
    False where this process had Ray already (nothing done)."""
    if ray.is_initialized():
        return False
    console.reclaim_library_loggers()  # Ray's import added its terminal handler
    env = {"env_vars": {"HARNESS_DATA": str(paths.data_dir()), "OMP_NUM_THREADS": "1"}}
    job_config = os.environ.get("RAY_JOB_CONFIG_JSON_ENV_VAR")  # set in a `ray job submit` driver
    if job_config:  # Ray refuses a key the job's runtime env sets already: the job's value stands
        job_env = (json.loads(job_config).get("runtime_env") or {}).get("env_vars") or {}
        env = {"env_vars": {k: v for k, v in env["env_vars"].items() if k not in job_env}}
    if address or os.environ.get("RAY_ADDRESS"):
        target = address or os.environ["RAY_ADDRESS"]
        check_reachable(target)
        ray.init(address=target, runtime_env=env, log_to_driver=False)
    else:
        init_local(LOCAL_CPUS, runtime_env=env, log_to_driver=False)
    return True


def placement(resources: Resources) -> tune.PlacementGroupFactory:
    """The trial's own bundle plus one per f-MDP actor, so actors never wait outside the trial."""
    return tune.PlacementGroupFactory(
        [{"CPU": resources.trial_cpus}] + [{"CPU": resources.actor_cpus}] * resources.max_actors
    )


def _trial_name(trial: Any) -> str:
    t = resolve_trial(trial.config)
    return f"{trial.trial_id}-{t['method']}-seed{t['seed']}"


class ProgressCallback(tune.Callback):
    """The sweep's progress lines (harness.console.SweepProgress), fed by Tune's events. Tune
    pickles its run config (callbacks too) for ``--resume``: the terminal stream is therefore
    looked up when the first event comes, never stored."""

    def __init__(self, labels: dict[str, str], every: float, level: int, with_setting: bool = False) -> None:
        """``with_setting``: the grid spans several settings, so each label names its trial's."""
        self.labels, self.every, self.level, self.with_setting = labels, every, level, with_setting
        self._progress: console.SweepProgress | None = None
        self._budgets: dict[str, int] = {}

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_progress": None}

    def _budget(self, config: dict[str, Any]) -> int:
        t = resolve_trial(config)
        key = trial_key(t)
        if key not in self._budgets:
            self._budgets[key] = TrialConfig.model_validate(t).stage2_steps
        return self._budgets[key]

    def _label(self, config: dict[str, Any]) -> str:
        t = resolve_trial(config)
        extra = self.labels.get(trial_key(t), "default")
        setting = f"{t['setting']} " if getattr(self, "with_setting", False) else ""  # absent in older pickles
        return f"{setting}{t['method']} seed {t['seed']}" + ("" if extra == "default" else f" ({extra})")

    def _waiting(self, config: dict[str, Any]) -> str:
        """Before a trial's first report: stage 1 where its method has an f-MDP; else the
        pretraining of a stage 2 that has one (SAIL, DCC: their first evaluation follows it), or
        stage 2's set-up."""
        t = resolve_trial(config)
        if METHODS[t["method"]].uses_fmdp:
            return "stage 1"
        return "pretraining" if TrialConfig.model_validate(t).imitation in ("sail", "dcc") else "starting"

    @property
    def progress(self) -> console.SweepProgress:
        if self._progress is None:
            out, log = console.terminal()
            self._progress = console.SweepProgress(
                self._budget, self._label, out, self.every, log, waiting=self._waiting
            )
        return self._progress

    def _table(self, trials: list[Any]) -> list[tuple[str, str, dict[str, Any]]]:
        return [(t.trial_id, t.status, t.config) for t in trials]

    def on_step_end(self, iteration: int, trials: list[Any], **info: Any) -> None:
        if self.level >= console.NORMAL:
            self.progress.status(self._table(trials))

    def on_trial_result(
        self, iteration: int, trials: list[Any], trial: Any, result: dict[str, Any], **info: Any
    ) -> None:
        self.progress.result(trial.trial_id, result.get(ENV_STEPS), result.get(EVAL_RETURN))

    def on_trial_complete(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        if self.level >= console.NORMAL:
            done = sum(t.status == "TERMINATED" for t in trials) + (trial.status != "TERMINATED")
            ret = (trial.last_result or {}).get(FINAL_RETURN)
            self.progress.ended(trial.trial_id, trial.config, ret, done, len(trials))

    def on_trial_recover(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        if self.level >= console.NORMAL:
            self.progress.retried(trial.config, _last_error_line(trial), trial.num_failures, trial.max_failures)

    def on_trial_error(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        if self.level >= console.NORMAL:
            self.progress.failed(trial.config, _last_error_line(trial))


class ResultsWriter(tune.Callback):
    """``harness sweep --results`` while the sweep runs: after each trial that finishes, the
    results file again with every trial finished so far, marked incomplete, so that a long
    sweep's results can be committed before it ends (the sweep writes it once more, complete, at
    its end). Listed before the MLflow logger, so a trial's run is FINISHED only once the file
    holds it. The trials already in the file count where this sweep (its ``analysis_run``, which
    a resumed sweep keeps) wrote them: a resumed grid's finished trials replay and replace their
    own, a resumed search's stay as Tune restores them; a new sweep of the experiment starts the
    file afresh. ``carried``: the trials a grid resumed from its results file took from it
    (run_sweep), which stay in the file."""

    def __init__(
        self,
        experiment: str,
        description: str,
        provenance: dict[str, Any],
        ceilings: dict[str, float],
        analysis_run: str,
        carried: list[dict[str, Any]] | None = None,
    ) -> None:
        self.experiment, self.description = experiment, description
        self.provenance, self.ceilings, self.analysis_run = provenance, ceilings, analysis_run
        self.carried = list(carried or [])

    def on_trial_complete(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        if not is_final(trial.last_result):  # stopped by the scheduler before its budget
            return
        config = resolve_trial(trial.config or {})
        entries = {trial_key(e["trial"]): e for e in self.carried}
        entries |= {trial_key(e["trial"]): e for e in unfinished_entries(self.experiment, self.analysis_run)}
        entries[trial_key(config)] = sweep_entry(config, trial.last_result, self.provenance)
        write_results_file(
            self.experiment,
            self.description,
            list(entries.values()),
            "",
            self.provenance,
            self.ceilings,
            False,
            self.analysis_run,
        )


def sweep_entry(config: dict[str, Any], metrics: dict[str, Any], provenance: dict[str, Any]) -> dict[str, Any]:
    """A finished trial as the results file holds it (harness.results.trial_entry), with the
    trial it went on from where the sweep ``extends`` others."""
    entry = trial_entry(config, metrics)
    source = provenance.get("extends", {}).get(trial_key(config))
    return {**entry, "extended_from": source} if source else entry


def _last_error_line(trial: Any) -> str:
    """The last line of a failed trial's error file (the exception), or a placeholder."""
    try:
        lines = [ln.strip() for ln in Path(trial.error_file).read_text().splitlines() if ln.strip()]
    except (OSError, TypeError):
        return "error (no error file)"
    return lines[-1][:300] if lines else "error"


def make_scheduler(spec: SweepSpec, trials: list[Any]) -> Any:
    """ASHA on eval/return against env_steps, up to the largest GAIfO budget of the spec."""
    from ray.tune.schedulers import ASHAScheduler

    sch = spec.scheduler
    assert sch is not None
    return ASHAScheduler(
        time_attr=ENV_STEPS,
        metric=EVAL_RETURN,
        mode="max",
        max_t=max(t.stage2_steps for t in trials),  # a trial's last result is its final one (harness.trial)
        grace_period=sch.grace_steps,
        reduction_factor=sch.reduction_factor,
    )


def imitator_expert_returns(settings: list[str]) -> tuple[dict[str, float], str]:
    """Each setting's ceiling (``algos.experts.imitator_ceiling``), where it has one, and the
    analysis table's lines for them: one per ceiling, and one naming the settings without."""
    from algos.experts import imitator_ceiling
    from harness.expert_training import experts_dir

    found = {name: imitator_ceiling(get_setting(name), experts_dir()) for name in settings}
    ceilings = {name: c for name, c in found.items() if c is not None}
    lines = [ceiling_sentence(name, ret) for name, ret in ceilings.items()]
    missing = [name for name in settings if name not in ceilings]
    if missing:
        lines.append(no_ceiling_sentence(missing))
    return ceilings, "\n\n".join(lines)


SWEEP_STATE = "harness-sweep.json"
"""Beside Tune's experiment state: the spec and the MLflow parent run of the sweep (for --resume)."""
DONE_DIR = "harness-done"
"""Done markers of finished trials (harness.trial), so a resumed sweep never trains one twice."""
PROGRESS_DIR = "harness-progress"
"""The GAIfO checkpoint of each unfinished trial (harness.trial), so a resumed one continues."""


def sweep_dir(experiment: str) -> Path:
    """Tune's folder of the experiment (its trials, checkpoints and experiment state)."""
    return paths.tune_storage() / experiment


def _start_or_resume(
    spec: SweepSpec,
    trials: list[Any],
    resume: bool,
    provenance: dict[str, Any],
    sources: dict[str, Extension],
    carried: Carried | None = None,
) -> tuple[str, str]:
    """(MLflow experiment id, parent run id): the interrupted sweep's on resume, else new ones.

    A new sweep's state holds its spec, its commit and (a grid) every trial config as this
    version of the harness resolves it, so that a resume by another version can be refused
    (_check_resumable) instead of training every trial again under new keys."""
    n_trials = spec.n_trials()
    folder = sweep_dir(spec.experiment)
    state_file = folder / SWEEP_STATE
    spec_json = spec.model_dump(mode="json")
    experiment_id = ensure_experiment(spec.experiment)
    if resume:  # run_sweep checked that it can (_check_resumable)
        parent_run_id = json.loads(state_file.read_text())["parent_run_id"]
        client().update_run(parent_run_id, status="RUNNING")  # it may have been closed FAILED or KILLED
        return experiment_id, parent_run_id
    tags = provenance_tags(provenance) | ({TAG_EXTENDS: ", ".join(spec.extends)} if spec.extends else {})
    if carried is not None:
        tags[TAG_CARRIED] = carried.tag()
    parent = start_parent_run(experiment_id, spec.experiment, {"n_trials": n_trials, "spec": spec.experiment}, tags)
    for stale in (DONE_DIR, PROGRESS_DIR):  # a fresh sweep reruns every trial from the start
        shutil.rmtree(folder / stale, ignore_errors=True)
    folder.mkdir(parents=True, exist_ok=True)
    seed_extensions(spec.experiment, sources)  # each extended trial's first checkpoint: its source's last
    tmp = folder / f".{SWEEP_STATE}.tmp"
    state: dict[str, Any] = {"spec": spec_json, "parent_run_id": parent, "experiment_id": experiment_id}
    state["git_commit"] = provenance.get("git_commit")
    if "extends" in provenance:
        state["extends"] = provenance["extends"]
    state["trials"] = [t.model_dump(mode="json") for t in trials]  # a search's: its base at each knob's bounds
    if carried is not None:  # a resume of this sweep keeps them as this one does
        state["carried"] = carried.entries
    tmp.write_text(json.dumps(state))
    tmp.replace(state_file)
    return experiment_id, parent


def run_sweep(
    spec: SweepSpec,
    address: str | None = None,
    verbose: int | None = None,
    use_cache: bool = True,
    resume: bool = False,
    write_results: bool = False,
) -> tuple[list[TrialRecord], dict[str, float], str]:
    """Run every trial of ``spec``; returns the finished trials' records, the analysis metrics and its table.

    ``use_cache``: read and fill the f-MDP cache (paths.fmdp_cache_dir()), so trials that differ
    only in what comes after stage 1 (sigma, method options) train each f-MDP once.
    ``resume``: continue the interrupted sweep of this experiment (same spec): finished trials
    are not run again, unfinished and errored ones continue from their last GAIfO checkpoint,
    and every trial keeps its one MLflow run under the same parent run.
    ``write_results``: also write ``results/<experiment>/trials.json`` (harness.results).
    ``verbose``: harness.console's levels (0 results only, 1 progress lines, 2 Tune's own
    output and every library's log on the terminal); None takes the command line's.

    One sweep of an experiment at a time: the sweep holds ``<tune storage>/.<experiment>.lock``
    throughout, and a second one is refused (UsageError) before it writes anything else.
    """
    trials = spec.trials()
    carried: Carried | None = None
    carried_file: dict[str, Any] | None = None  # the results file's header, where trials come from it now
    state_file = sweep_dir(spec.experiment) / SWEEP_STATE
    if resume and spec.search is None and not state_file.exists():  # Tune's state is elsewhere or lost
        carried_file, carried = _carried_from_results(spec, trials)
        resume = False  # a new sweep of the trials the file lacks
    elif resume:
        _check_resumable(spec, trials)
        saved = json.loads(state_file.read_text()).get("carried")
        carried = Carried(saved, None) if saved else None
    kept = set() if carried is None else carried.keys()
    to_run = [t for t in trials if trial_key(t.model_dump(mode="json")) not in kept]
    # the extended trials' sources, checked before anything is written; a resumed sweep's trials
    # have their checkpoints already, and its state the sources' records
    sources = {} if resume else extension_sources(spec, to_run)
    if address or (not ray.is_initialized() and os.environ.get("RAY_ADDRESS")):  # a Ray it would join
        check_reachable(address or os.environ["RAY_ADDRESS"])
    paths.check_tracking_store()
    # Demonstrations are read (and refused where missing or corrupt) before anything is written;
    # only the point mass's, built on first use, wait until the lock is held
    demonstrations: dict[str, dict[str, Any]] = {}
    deferred = []
    for name, draw in sorted({(t.setting, t.demo_draw) for t in trials}):
        setting = get_setting(name)
        files = [demonstration_path(paths.data_dir(), name, d.name, draw) for d in setting.demonstrators]
        if builds_own_demonstrations(setting) and not all(f.exists() for f in files):
            deferred.append((name, draw))
        else:
            demonstrations[demonstrations_key(name, draw)] = _summaries(name, draw)
    storage = paths.tune_storage()
    storage.mkdir(mode=0o700, parents=True, exist_ok=True)  # a search's --resume unpickles Tune's state from it
    lock = FileLock(str(storage / f".{spec.experiment}.lock"))
    try:
        lock.acquire(timeout=0)
    except Timeout:
        raise UsageError(
            f"experiment {spec.experiment!r} is being swept by another process (it holds {lock.lock_file}); "
            "wait for it to end, or give this spec another experiment name"
        ) from None
    try:
        for name, draw in deferred:
            demonstrations[demonstrations_key(name, draw)] = _summaries(name, draw)
        if carried_file is not None:
            _check_carried_demonstrations(spec.experiment, carried_file, demonstrations)
        level = console.verbosity() if verbose is None else verbose
        with console.library_output(f"sweep-{spec.experiment}", level) as (log, out):
            if log is not None and level >= console.NORMAL:
                print(f"Ray's, Tune's and MLflow's output: {log}", file=out, flush=True)
            if carried is not None and carried_file is not None and level >= console.NORMAL:
                print(
                    f"--resume: no Tune state of {spec.experiment!r} under {paths.tune_storage()}; "
                    f"{len(carried.entries)} finished trials kept from {results_file(spec.experiment)}, "
                    f"{len(to_run)} to run",
                    file=out,
                    flush=True,
                )
            return _run_sweep(
                spec, trials, demonstrations, address, level, use_cache, resume, write_results, sources, carried
            )
    finally:
        lock.release()


def _summaries(setting: str, draw: int) -> dict[str, Any]:
    """Each demonstrator's dataset summary (harness.provenance), its demonstrations loaded (the
    point mass's built on first use) and validated."""
    demos = load_demonstrations(get_setting(setting), paths.data_dir(), draw=draw)
    return {d: dataset_summary(ds) for d, ds in demos.items()}


@dataclass(frozen=True)
class Carried:
    """The finished trials that a grid resumed from its results file takes from it (run_sweep:
    ``--resume`` where Tune's state of the sweep is not, say on another machine): they stay in the
    results file and the analysis, and only the others run."""

    entries: list[dict[str, Any]]
    """The trials as the results file holds them (harness.results.trial_entry)."""
    analysis_run: str | None
    """The analysis run of the sweep that wrote them (None once this sweep's state holds them)."""

    def keys(self) -> set[str]:
        return {trial_key(e["trial"]) for e in self.entries}

    def tag(self) -> str:
        n = len(self.entries)
        return f"{n} trial{'' if n == 1 else 's'} of analysis run {self.analysis_run or 'unknown'}"


def _carried_from_results(spec: SweepSpec, trials: list[Any]) -> tuple[dict[str, Any], Carried]:
    """``--resume`` of a grid without Tune's state of it: the finished trials of its unfinished
    results file (harness.results.carried_entries) if they are trials of this very spec, else a
    UsageError (no such file: nothing to resume)."""
    file = results_file(spec.experiment)
    found = carried_entries(spec.experiment)
    if found is None:
        raise UsageError(
            f"--resume: no interrupted sweep {spec.experiment!r} under {paths.tune_storage()}, "
            f"nor an unfinished results file {file} (run it without --resume)"
        )
    body, entries = found
    keys = {trial_key(t.model_dump(mode="json")) for t in trials}
    strangers = [e["trial"] for e in entries if trial_key(e["trial"]) not in keys]
    if strangers:
        t = strangers[0]
        raise UsageError(
            f"--resume: {file} holds {len(strangers)} trial(s) that are not this spec's as this version of the "
            f"harness resolves it (the first: {t.get('method')} seed {t.get('seed')} on {t.get('setting')}); "
            "run it without --resume to start over"
        )
    if not keys - {trial_key(e["trial"]) for e in entries}:
        raise UsageError(f"--resume: {file} holds every trial of {spec.experiment!r} already; nothing is left to run")
    return body, Carried(entries, body.get("analysis_run"))


def _check_carried_demonstrations(
    experiment: str, header: dict[str, Any], demonstrations: dict[str, dict[str, Any]]
) -> None:
    """A UsageError unless the demonstrations here are those the results file's trials trained
    on (their content hashes)."""
    now = {name: {d: s["sha256"] for d, s in demos.items()} for name, demos in demonstrations.items()}
    then: dict[str, dict[str, str]] = header.get("demonstrations") or {}
    if then != now:
        differ = sorted(
            f"{name}/{d}"
            for name in set(now) | set(then)
            for d in set(now.get(name, {})) | set(then.get(name, {}))
            if now.get(name, {}).get(d) != then.get(name, {}).get(d)
        )
        raise UsageError(
            f"--resume: the demonstrations here are not those the trials of {results_file(experiment)} "
            f"trained on ({', '.join(differ)} differ); build those, or run it without --resume to start over"
        )


def _check_resumable(spec: SweepSpec, trials: list[Any]) -> None:
    """A UsageError unless the experiment has an interrupted sweep of this very spec whose trials
    this version of the harness resolves as the one that started it did (a new config field, a
    changed default: every trial key would differ, and every finished trial would train again)."""
    folder = sweep_dir(spec.experiment)
    state_file = folder / SWEEP_STATE
    if not state_file.exists() or (spec.search is not None and not tune.Tuner.can_restore(str(folder))):
        raise UsageError(
            f"--resume: no interrupted sweep {spec.experiment!r} under {paths.tune_storage()} (run it without --resume)"
        )
    state = json.loads(state_file.read_text())
    changed = UsageError(
        f"--resume: the spec of {spec.experiment!r} changed since the interrupted run "
        "(run it without --resume to start over)"
    )
    # Where the state holds its trials, their keys (below) stand for what the spec resolves to, so
    # a base or grid written another way that gives the same trials (a changed default pinned at
    # the value the sweep ran) is the same spec
    if not _same_spec(state["spec"], spec, trials_kept="trials" in state and spec.search is None):
        raise changed
    now = [t.model_dump(mode="json") for t in trials]
    started = f" (commit {state['git_commit']})" if state.get("git_commit") else ""
    advice = f"resume it with the version that started it{started}, or run without --resume to start over"
    # A search's trials are its base with the sampled knobs set, resolved when each starts: where
    # this version resolves the base otherwise, its unfinished and new samples would run under
    # other settings than its finished ones, so the base at each knob's bounds is compared too
    if "trials" in state:
        if [trial_key(t) for t in state["trials"]] != [trial_key(t) for t in now]:
            if not _same_spec(state["spec"], spec):  # the spec's own trials changed, not the harness
                raise changed
            raise UsageError(
                f"--resume: this version of the harness resolves the trials of {spec.experiment!r} differently "
                f"from the one that started it ({config_difference(state['trials'], now)}); {advice}"
            )
        return
    if spec.search is not None:  # a search's state written before it held them: nothing to compare
        return
    # A state written before it held the trials: finished trials whose done markers no key of
    # this version names would all train again
    done = folder / DONE_DIR
    markers = {p.stem for p in done.glob("*.json")} if done.is_dir() else set()
    if markers and not markers & {trial_key(t) for t in now}:
        raise UsageError(
            f"--resume: none of the {len(markers)} finished trials of {spec.experiment!r} has a trial config "
            f"this version of the harness resolves (a config field was added or its default changed); {advice}"
        )


@dataclass(frozen=True)
class Extension:
    """Where a trial of a sweep with ``extends`` starts: a finished trial of another sweep."""

    experiment: str
    trial: str
    """The finished trial's key (harness.trial.trial_key)."""
    steps: int
    """Its environment steps at the end: where this trial goes on from."""
    checkpoint: Path
    """Its final checkpoint, replay buffer included."""

    def record(self) -> dict[str, Any]:
        """What the MLflow run and the results file say of it."""
        return {"experiment": self.experiment, "trial": self.trial, "steps": self.steps}


def extension_sources(spec: SweepSpec, trials: list[TrialConfig]) -> dict[str, Extension]:
    """Under ``spec.extends``, each trial's source by the trial's key ({} without it); a
    UsageError naming the first trial that cannot be extended, before anything is written."""
    if not spec.extends:
        return {}
    finished: list[tuple[str, dict[str, Any]]] = []  # (experiment, trial config) of each finished trial
    for name in spec.extends:
        state_file = sweep_dir(name) / SWEEP_STATE
        if not state_file.exists():
            raise UsageError(f"extends: no sweep {name!r} under {paths.tune_storage()}")
        state = json.loads(state_file.read_text())
        if state["spec"].get("search") or "trials" not in state:
            raise UsageError(f"extends: {name!r} is a search, whose trials were sampled; only a grid's can be extended")
        done = sweep_dir(name) / DONE_DIR
        finished += [(name, t) for t in state["trials"] if (done / f"{trial_key(t)}.json").exists()]
    out: dict[str, Extension] = {}
    for t in trials:
        what = f"{t.setting} {t.method} seed {t.seed}"
        if t.imitation != "gaifo":
            raise UsageError(
                f"extends: trial {what} imitates with {t.imitation}; only GAIfO trials go on from a checkpoint"
            )
        if t.gaifo.step_decay > 0:
            raise UsageError(
                f"extends: trial {what} has gaifo.step_decay {t.gaifo.step_decay}: its step size follows its "
                "budget, so no shorter trial stopped where this one would be"
            )
        mine = _without_budget(t.model_dump(mode="json"))
        matches = [(name, o) for name, o in finished if _without_budget(o) == mine]
        if len(matches) > 1:
            raise UsageError(
                f"extends: trial {what} finished in both {matches[0][0]!r} and {matches[1][0]!r}; extend one"
            )
        if not matches:
            raise UsageError(
                f"extends: no finished trial of {', '.join(map(repr, spec.extends))} is trial {what} with fewer "
                f"gaifo.steps{_nearest(mine, [o for _, o in finished])}"
            )
        name, o = matches[0]
        key = trial_key(o)
        steps = int(json.loads((sweep_dir(name) / DONE_DIR / f"{key}.json").read_text())[ENV_STEPS])
        if steps >= t.gaifo.steps:
            raise UsageError(
                f"extends: trial {what} has {t.gaifo.steps} steps, no more than the {steps} it would go on from"
            )
        out[trial_key(t.model_dump(mode="json"))] = Extension(name, key, steps, _final_checkpoint(name, o, steps, what))
    return out


def _without_budget(trial: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in flatten(canonical_trial(trial)).items() if k != "gaifo.steps"}


def _nearest(mine: dict[str, Any], others: list[dict[str, Any]]) -> str:
    """' (the nearest differs in ...)': the finished trial whose config differs from ``mine`` (a
    flattened one, without its budget) in the fewest fields, and those fields."""
    if not others:
        return " (they have no finished trial)"
    flat = [_without_budget(o) for o in others]

    def differing(o: dict[str, Any]) -> list[str]:
        return sorted(k for k in o.keys() | mine.keys() if o.get(k, _ABSENT) != mine.get(k, _ABSENT))

    nearest = min(flat, key=lambda o: len(differing(o)))
    fields = differing(nearest)
    shown = ", ".join(
        f"{k} ({_shown(nearest.get(k, _ABSENT))} there, {_shown(mine.get(k, _ABSENT))} here)" for k in fields[:3]
    )
    return f" (the nearest differs in {shown}{f' and {len(fields) - 3} more' if len(fields) > 3 else ''})"


def _final_checkpoint(experiment: str, trial: dict[str, Any], steps: int, what: str) -> Path:
    """The finished ``trial``'s checkpoint at its last step ``steps``, with the replay buffer an
    off-policy generator needs to go on; a sweep of an earlier version kept that one only in its
    progress folder."""
    from algos.gaifo import CHECKPOINT_REPLAY, OFF_POLICY
    from algos.imitation import UnreadableCheckpoint, has_checkpoint, read_state

    key = trial_key(trial)
    off_policy = trial["gaifo"]["generator"] in OFF_POLICY  # a resolved config: the preset's generator
    for folder in (
        sweep_dir(experiment) / DONE_DIR / f"{key}{FINAL_CHECKPOINT}",
        sweep_dir(experiment) / PROGRESS_DIR / key,
    ):
        if not has_checkpoint(folder) or (off_policy and not (folder / CHECKPOINT_REPLAY).is_file()):
            continue
        try:
            if int(read_state(folder)["num_timesteps"]) == steps:
                return folder
        except UnreadableCheckpoint:
            continue
    buffer = " with its replay buffer" if off_policy else ""
    raise UsageError(
        f"extends: {experiment!r} kept no readable checkpoint{buffer} of trial {what} at its last step, {steps}"
    )


def seed_extensions(experiment: str, sources: dict[str, Extension]) -> None:
    """A new sweep's extended trials: each source's checkpoint copied into the trial's progress
    folder, where the trial continues from it as a resumed one would."""
    progress = sweep_dir(experiment) / PROGRESS_DIR
    for key, source in sources.items():
        tmp = progress / f".{key}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(source.checkpoint, tmp)
        tmp.rename(progress / key)


TRIAL_FIELDS = ("base", "grid")
"""The fields of a (profile-applied) sweep spec that say which trials it runs."""


def _same_spec(saved: dict[str, Any], spec: SweepSpec, trials_kept: bool = False) -> bool:
    """Whether the spec an interrupted sweep saved is ``spec``; a field the saved one lacks (one
    added to the spec format since, at the top or inside a section such as ``resources``) counts
    as unchanged where ``spec`` leaves it at its default. ``trials_kept``: the sweep's state also
    holds its trials, which the caller compares by key, so ``TRIAL_FIELDS`` are left to that."""
    now = spec.model_dump(mode="json")
    if trials_kept:
        saved = {k: v for k, v in saved.items() if k not in TRIAL_FIELDS}
        now = {k: v for k, v in now.items() if k not in TRIAL_FIELDS}
    return _same_fields(saved, now, SweepSpec)


def _same_fields(saved: dict[str, Any], now: dict[str, Any], model: type[BaseModel]) -> bool:
    """``_same_spec`` for one model's fields (``now`` is a dump of ``model``)."""
    if saved.keys() - now.keys():
        return False
    for name, value in now.items():
        field = model.model_fields.get(name)
        if name not in saved:
            if field is None:
                return False
            default = field.get_default(call_default_factory=True)
            if value != (default.model_dump(mode="json") if isinstance(default, BaseModel) else default):
                return False
        elif (
            isinstance(value, dict)
            and isinstance(saved[name], dict)
            and field is not None
            and isinstance(field.annotation, type)
            and issubclass(field.annotation, BaseModel)
        ):
            if not _same_fields(saved[name], value, field.annotation):
                return False
        elif saved[name] != value:
            return False
    return True


def config_difference(before: list[dict[str, Any]], after: list[dict[str, Any]]) -> str:
    """The first fields in which two lists of trial configs (the same grid, in order) differ:
    'gaifo.step_decay_of: absent then, 'bound' now'."""
    if len(before) != len(after):
        return f"{len(before)} trials then, {len(after)} now"
    for b, a in zip(before, after):
        fb, fa = flatten(canonical_trial(b)), flatten(canonical_trial(a))
        changed = sorted(k for k in fb.keys() | fa.keys() if fb.get(k, _ABSENT) != fa.get(k, _ABSENT))
        if changed:
            shown = [f"{k}: {_shown(fb.get(k, _ABSENT))} then, {_shown(fa.get(k, _ABSENT))} now" for k in changed[:3]]
            more = f" and {len(changed) - 3} more" if len(changed) > 3 else ""
            return "; ".join(shown) + more
    return "the same fields, other values"


_ABSENT = object()


def _shown(value: Any) -> str:
    return "absent" if value is _ABSENT else repr(value)


@contextlib.contextmanager
def _ctrl_c_stops_gracefully() -> Iterator[threading.Event]:
    """While Tune runs: the first Ctrl-C (SIGINT) sets the event it yields and asks Tune to stop
    gracefully (its SIGUSR1: it checkpoints the experiment, stops the trials and returns from
    ``fit``), a second one raises KeyboardInterrupt at once. Tune's own SIGINT handler does the
    same but leaves no trace of it, and Tune marks the trials it stopped TERMINATED like the ones
    that ended, so only this event tells a stopped sweep from an ended one."""
    stopped = threading.Event()
    if threading.current_thread() is not threading.main_thread():  # signals reach the main thread only
        yield stopped
        return
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGUSR1)}
    disabled = os.environ.get(TUNE_OWN_SIGINT)

    def on_ctrl_c(signum: int, frame: Any) -> None:
        stopped.set()
        signal.signal(signal.SIGINT, previous[signal.SIGINT])  # the next one stops at once
        if signal.getsignal(signal.SIGUSR1) is not previous[signal.SIGUSR1]:  # Tune's, once its run began
            signal.raise_signal(signal.SIGUSR1)
        else:
            raise KeyboardInterrupt

    os.environ[TUNE_OWN_SIGINT] = "1"
    signal.signal(signal.SIGINT, on_ctrl_c)
    try:
        yield stopped
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if disabled is None:
            os.environ.pop(TUNE_OWN_SIGINT, None)
        else:
            os.environ[TUNE_OWN_SIGINT] = disabled


TUNE_OWN_SIGINT = "TUNE_DISABLE_SIGINT_HANDLER"
"""Set, Tune installs no SIGINT handler of its own (harness.sweep._ctrl_c_stops_gracefully's
takes its place); its SIGUSR1 handler, the same graceful stop, it installs always."""


def _run_sweep(
    spec: SweepSpec,
    trials: list[Any],
    demonstrations: dict[str, dict[str, Any]],
    address: str | None,
    verbose: int,
    use_cache: bool,
    resume: bool,
    write_results: bool,
    sources: dict[str, Extension],
    carried: Carried | None = None,
) -> tuple[list[TrialRecord], dict[str, float], str]:
    provenance: dict[str, Any] = {
        "git_commit": git_commit(),
        "description": spec.description,
        "demonstrations": demonstrations,
    }
    if spec.extends:
        provenance["extends"] = (
            json.loads((sweep_dir(spec.experiment) / SWEEP_STATE).read_text()).get("extends", {})
            if resume
            else {key: source.record() for key, source in sources.items()}
        )
    started = init_ray(address)  # an unreachable cluster stops the sweep before its MLflow runs exist
    try:
        experiment_id, parent = _start_or_resume(spec, trials, resume, provenance, sources, carried)
        try:
            return _sweep_under(
                spec, trials, experiment_id, parent, provenance, verbose, use_cache, resume, write_results, carried
            )
        except BaseException as exc:  # the analysis run does not stay RUNNING (--resume finishes it later)
            stopped = isinstance(exc, (KeyboardInterrupt, SweepStopped))
            client().set_terminated(parent, "KILLED" if stopped else "FAILED")
            raise
    finally:
        if started:  # here, while the libraries' output goes to the log: Ray prints the messages it
            ray.shutdown()  # held back (a lost node's, say) when it disconnects, not into --json's output


def _sweep_under(
    spec: SweepSpec,
    trials: list[Any],
    experiment_id: str,
    parent: str,
    provenance: dict[str, Any],
    verbose: int,
    use_cache: bool,
    resume: bool,
    write_results: bool,
    carried: Carried | None = None,
) -> tuple[list[TrialRecord], dict[str, float], str]:
    """The sweep's Tune run under its analysis run ``parent``, then the analysis; ``carried``:
    the trials taken from the results file, which Tune does not run and the analysis counts."""
    kept = [] if carried is None else carried.entries
    param_space: dict[str, Any] = {
        "data_dir": str(paths.data_dir()),
        "cache_dir": str(paths.fmdp_cache_dir()) if use_cache else None,
        "done_dir": str(sweep_dir(spec.experiment) / DONE_DIR),
        "progress_dir": str(sweep_dir(spec.experiment) / PROGRESS_DIR),
        "resources": spec.resources.model_dump(),
    }
    tune_config: dict[str, Any] = {"reuse_actors": spec.resources.reuse_processes}
    labels: dict[str, str] = {}
    if spec.search is None:
        dumps = [t.model_dump(mode="json") for t in trials]
        labels = {trial_key(d): lab for d, lab in zip(dumps, config_labels([flatten(d) for d in dumps]))}
        kept_keys = set() if carried is None else carried.keys()
        param_space["trial"] = tune.grid_search([d for d in dumps if trial_key(d) not in kept_keys])
    else:  # Optuna samples the knobs; each trial is the base with them set (harness.config.resolve_trial)
        from ray.tune.search import ConcurrencyLimiter
        from ray.tune.search.optuna import OptunaSearch

        param_space["trial"] = spec.base
        param_space["search"] = {k: d.to_tune() for k, d in spec.search.space.items()}
        searcher = OptunaSearch(metric=EVAL_RETURN, mode="max", seed=spec.search.seed)
        tune_config["search_alg"] = ConcurrencyLimiter(searcher, max_concurrent=spec.search.max_concurrent)
        tune_config["num_samples"] = spec.search.num_samples
    if spec.scheduler is not None:
        tune_config["scheduler"] = make_scheduler(spec, trials)
    trainable = tune.with_resources(tune_trainable, placement(spec.resources))
    ceilings, ceiling_lines = imitator_expert_returns(sorted({t.setting for t in trials}))
    callbacks: list[tune.Callback] = []
    if write_results:
        callbacks.append(ResultsWriter(spec.experiment, spec.description, provenance, ceilings, parent, kept))
    callbacks += [
        MlflowTrialLogger(experiment_id, parent, labels, provenance),
        ProgressCallback(labels, PROGRESS_EVERY, verbose, len({t.setting for t in trials}) > 1),
    ]
    if resume and spec.search is not None:  # Tune restores the trials and the searcher's state
        tuner = tune.Tuner.restore(  # the same param space (the spec is the same): Tune's grid goes on from it
            str(sweep_dir(spec.experiment)),
            trainable,
            resume_unfinished=True,
            resume_errored=True,
            param_space=param_space,
        )
    else:  # a grid resumes as a new Tuner over the same grid: nothing of Tune's state is unpickled;
        # finished trials replay from their done markers, unfinished ones continue from their
        # progress checkpoints, and each finds its MLflow run by its config hash
        tuner = tune.Tuner(
            trainable,
            param_space=param_space,
            tune_config=tune.TuneConfig(
                trial_name_creator=_trial_name, trial_dirname_creator=_trial_name, **tune_config
            ),
            run_config=tune.RunConfig(
                name=spec.experiment,
                storage_path=str(paths.tune_storage()),
                callbacks=callbacks,
                failure_config=tune.FailureConfig(max_failures=spec.resources.max_failures),
                checkpoint_config=tune.CheckpointConfig(num_to_keep=2),
                verbose=1 if verbose >= console.VERBOSE else 0,  # below that, the progress lines
            ),
        )
    markers = sweep_dir(spec.experiment) / DONE_DIR
    replaying = (  # a resumed grid's trials that finished before: Tune replays them from their markers
        set()
        if spec.search is not None
        else {k for k in map(trial_key, param_space["trial"]["grid_search"]) if (markers / f"{k}.json").exists()}
    )
    with _ctrl_c_stops_gracefully() as ctrl_c:
        grid = tuner.fit()
    # Tune returns from fit also when a signal stopped it (the running trials then TERMINATED
    # like finished ones, the others PENDING; a search short of its samples): no end of the sweep
    total = spec.search.num_samples if spec.search is not None else len(trials) - len(kept)
    if ctrl_c.is_set() or grid.num_terminated + grid.num_errors < max(total, len(grid)):
        finals = [grid[i] for i in range(len(grid)) if grid[i].error is None and is_final(grid[i].metrics)]
        # the trials whose end Tune took in (the results file and MLflow hold them), and those of a
        # resumed grid that had finished before, replayed or not yet; not a trial that wrote its done
        # marker as the signal came, before Tune took in its end (--resume replays it)
        done = (
            len(finals)
            if spec.search is not None
            else len({trial_key((r.config or {})["trial"]) for r in finals} | replaying)
        )
        raise SweepStopped(spec.experiment, done + len(kept), total + len(kept))
    finished: list[tuple[dict[str, Any], dict[str, Any]]] = []
    figures: list[tuple[str, str, dict[str, Any]]] = []
    stopped = 0
    for result in (grid[i] for i in range(len(grid))):
        if result.error is None and result.metrics is not None and is_final(result.metrics):
            finished.append((resolve_trial(result.config or {}), result.metrics))
            key = trial_key(resolve_trial(result.config or {}))
            figures.append((key, str(result.metrics.get("trial_id")), json.loads(result.metrics.get(DETAIL) or "{}")))
        elif result.error is None and result.metrics and EVAL_RETURN in result.metrics:
            stopped += 1  # ended by the scheduler before its budget
    if labels:  # a grid: what varies across the whole grid, as the MLflow runs are named
        names = [labels.get(trial_key(t), "default") for t, _ in finished]
    else:  # a search: what varies across the finished samples
        names = config_labels([flatten(t) for t, _ in finished])
    outcomes = [record_from_result(t, m, lab) for (t, m), lab in zip(finished, names)]
    ran = len(outcomes)
    outcomes += [record_from_entry(e, labels.get(trial_key(e["trial"]), "default")) for e in kept]
    metrics, table = summarise(outcomes)
    metrics["summary/trials_failed"] = float(len(grid) - ran - stopped)
    metrics["summary/trials_stopped_early"] = float(stopped)
    for name, ret in ceilings.items():
        metrics[ceiling_key(name)] = ret
    if ceiling_lines:
        table += f"\n\n{ceiling_lines}"
    log_feasibility_figures(experiment_id, parent, figures)
    log_final_checkpoints(experiment_id, parent, sweep_dir(spec.experiment) / DONE_DIR, figures)
    log_analysis(parent, metrics, table, summary_figure(outcomes) if outcomes else None, mean_curves(outcomes))
    if write_results and (finished or kept):  # a sweep whose every trial failed leaves an earlier file alone
        entries = kept + [sweep_entry(t, m, provenance) for t, m in finished]
        write_results_file(spec.experiment, spec.description, entries, table, provenance, ceilings, True, parent)
    return outcomes, metrics, table
