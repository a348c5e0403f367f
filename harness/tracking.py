"""MLflow from the driver only: one run per trial (child of the sweep's parent run).

A Tune callback creates each trial's run when it starts, logs the config fields its method reads
as params (the whole config as the ``trial_config`` tag),
``eval/return``, ``feasibility/<demonstrator>/mean_weight`` and stage 2's training diagnostics
(``train/...``) as metrics against environment steps, the per-trajectory weights and the learning curve as artifacts, and closes the run with the
trial's status. Each run is tagged with the checkout's commit (``git_commit``), the spec's
``description`` and the digest of its setting's demonstrations (``demonstrations_sha256``), and
has every demonstrator's demonstrations as an MLflow dataset input (name ``setting/demonstrator``,
digest their content hash). Workers never touch the sqlite file.
"""

from __future__ import annotations

import json
import math
import os
import time
from contextlib import closing
from pathlib import Path
from typing import Any

import mlflow
from mlflow.entities import Dataset, DatasetInput, InputTag, Metric, Param
from mlflow.tracking import MlflowClient
from ray.tune import Callback

from algos.pipeline import demonstration_path
from algos.trial import METHODS
from harness import paths
from harness.config import TrialConfig, param_strings, resolve_trial
from harness.provenance import demonstrations_key, provenance_tags
from harness.results import (
    DETAIL,
    DONE,
    ENV_STEPS,
    EVAL_RETURN,
    FINAL_RETURN,
    METRIC_PREFIXES,
    REPLAYED,
    RESUMED_CURVE,
    ROLE_ANALYSIS,
    TAG_CONFIG,
    TAG_EXTENDS,
    TAG_METHOD,
    TAG_RESUMED_AT,
    TAG_ROLE,
    TAG_SETTING,
    TAG_TRIAL_CONFIG,
    TAG_TRIAL_ID,
    TAG_TRIAL_KEY,
    extension_tag,
)


def client() -> MlflowClient:
    """The MLflow client on the tracking store; the embedded store's artifact paths are first
    moved to where the store now is (``relocate_artifacts``)."""
    relocate_artifacts()
    return MlflowClient(tracking_uri=paths.tracking_uri())


def relocate_artifacts() -> int:
    """Point the embedded sqlite store's artifact locations at its own ``mlruns/artifacts``.

    MLflow records each experiment's and run's artifact location as an absolute file URI, so a
    store moved or copied elsewhere (another disk, another user's home, a laptop) would show runs
    whose artifacts it cannot find. An experiment this harness created keeps its artifacts in
    ``<artifact root>/<name>``; where that root is not the store's own (the store and its
    artifacts were moved or copied together), the experiment's, its runs' and its logged models'
    locations are rewritten to the store's root. Returns how many experiments moved (a line on
    stderr says so); a tracking server or a database elsewhere is left alone."""
    import sqlite3
    import sys

    db = paths.mlruns_dir() / "mlflow.db"
    if "MLFLOW_TRACKING_URI" in os.environ or not db.exists():
        return 0
    root = paths.artifact_root()
    moved = 0
    with closing(sqlite3.connect(db, timeout=60)) as con, con:
        tables = {name for (name,) in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if "experiments" not in tables:
            return 0
        for exp_id, name, location in con.execute(
            "SELECT experiment_id, name, artifact_location FROM experiments"
        ).fetchall():
            old_root, _, leaf = (location or "").rpartition("/")
            ours = leaf == name and old_root.startswith("file://") and old_root.endswith("/mlruns/artifacts")
            if not ours or old_root == root:
                continue
            new = f"{root}/{name}"
            con.execute("UPDATE experiments SET artifact_location = ? WHERE experiment_id = ?", (new, exp_id))
            for table, column in (("runs", "artifact_uri"), ("logged_models", "artifact_location")):
                if table in tables:
                    con.execute(
                        f"UPDATE {table} SET {column} = ? || substr({column}, ?) "
                        f"WHERE experiment_id = ? AND substr({column}, 1, ?) = ?",
                        (new, len(location) + 1, exp_id, len(location), location),
                    )
            moved += 1
    if moved:
        print(f"harness: the MLflow store moved: {moved} experiments' artifact paths now under {root}", file=sys.stderr)
    return moved


EXPERIMENT_KIND, MODEL_TRAINING = "mlflow.experimentKind", "custom_model_development"
"""The experiment tag that marks a model-training experiment in MLflow 3 (its UI still opens an
experiment on the GenAI overview in a browser that never chose "Model training": ``harness ui``
prints each experiment's runs page, harness.cli.runs_page)."""


def ensure_experiment(name: str) -> str:
    """The experiment's id, created once (before any worker starts). On the embedded sqlite store
    its artifacts go under mlruns/artifacts; a tracking server (MLFLOW_TRACKING_URI http://...)
    keeps them where the server says (its --artifacts-destination), reachable from every node."""
    c = client()
    exp = c.get_experiment_by_name(name)
    if exp is not None:
        return exp.experiment_id
    tags = {EXPERIMENT_KIND: MODEL_TRAINING}
    if paths.tracking_uri().startswith(("http://", "https://")):
        return c.create_experiment(name, tags=tags)
    return c.create_experiment(name, artifact_location=f"{paths.artifact_root()}/{name}", tags=tags)


def trial_run_name(cfg: TrialConfig, label: str = "default") -> str:
    """``<setting>-<method>[-<what else varies>]-seed<k>``, so runs differ by name in the UI."""
    middle = "" if label == "default" else f"-{label.replace(', ', '-')}"
    return f"{cfg.setting}-{cfg.method}{middle}-seed{cfg.seed}"


def search_label(config: dict[str, Any]) -> str:
    """The sampled knobs of a search trial, as a config label."""
    return ", ".join(
        f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in sorted(config.get("search", {}).items())
    )


class MlflowTrialLogger(Callback):
    """Tune callback on the driver; see the module docstring.

    Resumable: Tune pickles its callbacks with the experiment and restores them with
    ``harness sweep --resume``. A trial that already has a run (its ``trial_id`` tag in this
    experiment under this parent) gets that run back, never a second one; a run that is already
    FINISHED is left as it is (its trial is replayed from its done marker, see harness.trial), and
    so is one that holds its final evaluation but was not closed when the driver died (it is
    closed as FINISHED).
    A resumed run gets no evaluation it has already, and those it lacks (its trial checkpoints
    before the driver logs) from the curve the trial's first result after the resume carries;
    and a ``resumed_at_step`` tag. A trial that Tune retries within the sweep (its worker died;
    ``resources.max_failures``) is resumed the same way into the same run.
    """

    def __init__(
        self,
        experiment_id: str,
        parent_run_id: str | None,
        labels: dict[str, str] | None = None,
        provenance: dict[str, Any] | None = None,
    ) -> None:
        self.experiment_id = experiment_id
        self.parent_run_id = parent_run_id
        self.labels = dict(labels or {})
        """Grid sweeps: the config label of each trial (by harness.trial.trial_key)."""
        self.provenance = dict(provenance or {})
        """The sweep's commit, description and demonstrations (harness.provenance)."""
        self.run_ids: dict[str, str] = {}
        self.finished: set[str] = set()
        self.logged_until: dict[str, int] = {}
        self.resumed_at: dict[str, int] = {}
        self._client: MlflowClient | None = None

    def __getstate__(self) -> dict[str, Any]:
        # Tune pickles callbacks into the experiment state; the client (an sqlite engine) stays out
        return {
            "experiment_id": self.experiment_id,
            "parent_run_id": self.parent_run_id,
            "labels": self.labels,
            "provenance": self.provenance,
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        MlflowTrialLogger.__init__(
            self, state["experiment_id"], state["parent_run_id"], state.get("labels"), state.get("provenance")
        )

    @property
    def client(self) -> MlflowClient:
        if self._client is None:
            self._client = client()
        return self._client

    def on_trial_start(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        if trial.trial_id in self.run_ids:
            return
        from harness.trial import trial_key

        resolved = resolve_trial(trial.config)
        key = trial_key(resolved)
        existing = find_trial_run(self.client, self.experiment_id, self.parent_run_id, key, trial.trial_id)
        if existing is not None:  # a resumed sweep: this trial's run exists already
            self.run_ids[trial.trial_id] = existing.info.run_id
            if existing.info.status == "FINISHED":
                self.finished.add(trial.trial_id)
            elif FINAL_RETURN in existing.data.metrics:
                # the trial's last result reached the run, but the driver died before it closed
                # the run: it is finished (its trial replays from its done marker)
                self.client.set_terminated(existing.info.run_id, "FINISHED")
                self.finished.add(trial.trial_id)
            else:
                self.client.update_run(existing.info.run_id, status="RUNNING")
                # what the run has already is not logged a second time (a trial without a
                # checkpoint starts over from step 0)
                history = self.client.get_metric_history(existing.info.run_id, EVAL_RETURN)
                self.logged_until[trial.trial_id] = max((m.step for m in history), default=-1)
            if not existing.data.params:  # the driver died between creating the run and its params
                self._log_params(existing.info.run_id, TrialConfig.model_validate(resolved))
            return
        cfg = TrialConfig.model_validate(resolved)
        label = search_label(trial.config) or self.labels.get(key, "default")
        full = cfg.model_dump(mode="json")
        tags = {TAG_TRIAL_ID: trial.trial_id, TAG_TRIAL_KEY: key, TAG_SETTING: cfg.setting}
        tags.update({TAG_METHOD: cfg.method, TAG_CONFIG: label})
        tags[TAG_TRIAL_CONFIG] = json.dumps(full, separators=(",", ":"), sort_keys=True)
        demo_key = demonstrations_key(cfg.setting, cfg.demo_draw)
        tags.update(provenance_tags(self.provenance, demo_key) if self.provenance else {})
        if self.parent_run_id:
            tags["mlflow.parentRunId"] = self.parent_run_id
        source = self.provenance.get("extends", {}).get(key)
        if source is not None:
            tags[TAG_EXTENDS] = extension_tag(source)
        run = self.client.create_run(self.experiment_id, run_name=trial_run_name(cfg, label), tags=tags)
        self.run_ids[trial.trial_id] = run.info.run_id
        if source is not None:  # logged like a resumed run's (its first result carries its source's
            self.logged_until[trial.trial_id] = -1  # evaluations), but without a resumed_at_step tag
            self.resumed_at[trial.trial_id] = 0
        self._log_params(run.info.run_id, cfg)

    def _log_params(self, run_id: str, cfg: TrialConfig) -> None:
        """The params (only the fields this trial's method reads: the whole config is a tag) and
        the demonstrations as dataset inputs."""
        full = cfg.model_dump(mode="json")
        in_use = cfg.sections_in_use()
        params = [Param(k, v) for k, v in param_strings({k: v for k, v in full.items() if k in in_use}).items()]
        for i in range(0, len(params), 100):  # one call per hundred (MLflow's limit per batch)
            self.client.log_batch(run_id, params=params[i : i + 100])
        demos = self.provenance.get("demonstrations", {}).get(demonstrations_key(cfg.setting, cfg.demo_draw))
        if demos:
            self.client.log_inputs(run_id, datasets=demonstration_inputs(cfg.setting, demos, cfg.demo_draw))

    def on_trial_recover(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        """A failed trial that Tune retries: from its checkpoint, like a resumed one."""
        run_id = self.run_ids.get(trial.trial_id)
        if run_id is None or trial.trial_id in self.finished:
            return
        history = self.client.get_metric_history(run_id, EVAL_RETURN)
        self.logged_until[trial.trial_id] = max((m.step for m in history), default=-1)
        self.resumed_at.pop(trial.trial_id, None)

    def on_trial_result(self, iteration: int, trials: list, trial: Any, result: dict, **info: Any) -> None:
        run_id = self.run_ids.get(trial.trial_id)
        if run_id is None or trial.trial_id in self.finished:
            return
        if result.get(REPLAYED) and FINAL_RETURN in self.client.get_run(run_id).data.metrics:
            return  # a finished trial's stored result, logged already before the driver died
        if trial.trial_id in self.logged_until and trial.trial_id not in self.resumed_at:
            # the first result after a resume: > 0 when the trial continued from a checkpoint
            self.resumed_at[trial.trial_id] = int(result.get(ENV_STEPS, 0))
            self.client.set_tag(run_id, TAG_RESUMED_AT, str(self.resumed_at[trial.trial_id]))
        step = int(result.get(ENV_STEPS, 0))
        if not result.get(DONE) and step <= self.logged_until.get(trial.trial_id, -1):
            return
        if trial.trial_id in self.logged_until:  # resumed: evaluations the checkpoint holds but the run lacks
            self._fill_gap(run_id, trial.trial_id, result, step)
        now = int(time.time() * 1000)
        metrics = [
            Metric(key, float(value), now, step)
            for key, value in result.items()
            if key.startswith(METRIC_PREFIXES) and isinstance(value, (int, float)) and math.isfinite(value)
        ]
        if metrics:
            self.client.log_batch(run_id, metrics=metrics)
        if result.get(DETAIL):  # its figures are drawn once the sweep ends (log_feasibility_figures)
            self.client.log_dict(run_id, json.loads(result[DETAIL]), "feasibility.json")

    def _fill_gap(self, run_id: str, trial_id: str, result: dict, step: int) -> None:
        """Log the evaluations between the run's last logged one and ``step`` from the curve the
        result carries (a resumed trial's first result, or the final one), once."""
        if result.get(RESUMED_CURVE):
            curve = json.loads(result[RESUMED_CURVE])
        elif result.get(DETAIL):
            curve = json.loads(result[DETAIL]).get("curve") or []
        else:
            curve = []
        last = self.logged_until[trial_id]
        now = int(time.time() * 1000)
        gap = [Metric(EVAL_RETURN, float(ret), now, int(s)) for s, ret in curve if last < int(s) < step]
        for i in range(0, len(gap), 1000):  # MLflow's limit per batch
            self.client.log_batch(run_id, metrics=gap[i : i + 1000])
        self.logged_until[trial_id] = max(last, step)

    def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        if trial.trial_id in self.run_ids and trial.trial_id not in self.finished:
            self.client.set_terminated(self.run_ids[trial.trial_id], "FINISHED")

    def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        if trial.trial_id in self.run_ids and trial.trial_id not in self.finished:
            self.client.set_terminated(self.run_ids[trial.trial_id], "FAILED")

    def on_experiment_end(self, trials: list, **info: Any) -> None:
        """A sweep stopped before its trials ended (Ctrl-C, SIGTERM): the runs of the trials that
        neither finished nor failed are closed KILLED, not left RUNNING (``--resume`` sets them
        RUNNING again)."""
        for trial in trials:
            run_id = self.run_ids.get(trial.trial_id)
            if run_id is None or trial.trial_id in self.finished:
                continue
            if self.client.get_run(run_id).info.status == "RUNNING":
                self.client.set_terminated(run_id, "KILLED")


def demonstration_inputs(setting: str, summaries: dict[str, dict[str, Any]], draw: int = 0) -> list[DatasetInput]:
    """One MLflow dataset input per demonstrator of ``setting``: its file, content hash, size."""
    out = []
    for name, summary in sorted(summaries.items()):
        profile = {k: v for k, v in summary.items() if k != "sha256"}
        dataset = Dataset(
            name=f"{demonstrations_key(setting, draw)}/{name}",
            digest=summary["sha256"][:32],
            source_type="local",
            source=str(demonstration_path(paths.data_dir(), setting, name, draw)),
            schema=json.dumps({"format": "harness demonstrations, version 1", "obs_dim": summary["obs_dim"]}),
            profile=json.dumps(profile),
        )
        out.append(DatasetInput(dataset, [InputTag("mlflow.data.context", "training")]))
    return out


def start_parent_run(
    experiment_id: str, spec_name: str, params: dict[str, Any], tags: dict[str, str] | None = None
) -> str:
    c = client()
    run = c.create_run(experiment_id, run_name=f"{spec_name}-analysis", tags={TAG_ROLE: ROLE_ANALYSIS, **(tags or {})})
    for k, v in params.items():
        c.log_param(run.info.run_id, k, v)
    return run.info.run_id


def find_trial_run(client: MlflowClient, experiment_id: str, parent_run_id: str | None, key: str, trial_id: str) -> Any:
    """The run of the trial with config hash ``key`` under ``parent_run_id``, or (runs logged
    before runs carried their key) of Tune's ``trial_id``; None if it has none yet."""
    under = f" and tags.mlflow.parentRunId = '{parent_run_id}'" if parent_run_id else ""
    for query in (f"tags.{TAG_TRIAL_KEY} = '{key}'", f"tags.{TAG_TRIAL_ID} = '{trial_id}'"):
        runs = client.search_runs([experiment_id], filter_string=query + under, max_results=1)
        if runs:
            return runs[0]
    return None


def log_feasibility_figures(
    experiment_id: str, parent_run_id: str, finished: list[tuple[str, str, dict[str, Any]]]
) -> None:
    """Each finished trial's weight histograms (methods that score demonstrations) and one f-MDP
    rollout per demonstrator (ours) into its run: ``finished`` holds (trial key, Tune's trial id,
    decoded detail).
    Drawn by the driver once the sweep has ended, not in Tune's result callback."""
    import matplotlib.pyplot as plt

    from harness.plots import fmdp_rollout, weight_histograms

    c = client()
    for key, trial_id, data in finished:
        method = METHODS.get(str(data.get("method")))
        if method is None or not method.estimates_feasibility or not data.get("weights"):
            continue
        run = find_trial_run(c, experiment_id, parent_run_id, key, trial_id)
        if run is None:
            continue
        run_id = run.info.run_id
        fig = weight_histograms(data["weights"], data.get("feasible"))
        c.log_figure(run_id, fig, "feasibility/weights_histogram.png")
        plt.close(fig)
        for name, rec in (data.get("fmdp") or {}).items():
            fig = fmdp_rollout(name, rec["example_rollout"], rec["example_demo"])
            c.log_figure(run_id, fig, f"feasibility/rollout_{name}.png")
            plt.close(fig)


def log_final_checkpoints(
    experiment_id: str, parent_run_id: str, done_dir: Path, finished: list[tuple[str, str, Any]]
) -> None:
    """Each finished trial's last checkpoint (harness.trial.FINAL_CHECKPOINT) into its run as the
    ``checkpoint/`` artifact, once (a resumed sweep does not log it again); ``finished`` holds
    (trial key, Tune's trial id, anything)."""
    from algos.gaifo import CHECKPOINT_REPLAY
    from harness.trial import FINAL_CHECKPOINT

    c = client()
    for key, trial_id, _ in finished:
        folder = done_dir / f"{key}{FINAL_CHECKPOINT}"
        run = find_trial_run(c, experiment_id, parent_run_id, key, trial_id) if folder.is_dir() else None
        if run is not None and not c.list_artifacts(run.info.run_id, "checkpoint"):
            for file in sorted(folder.iterdir()):
                if file.is_file() and file.name != CHECKPOINT_REPLAY:  # the replay buffer stays with the sweep
                    c.log_artifact(run.info.run_id, str(file), "checkpoint")


def log_analysis(
    parent_run_id: str,
    summary: dict[str, float],
    table_md: str,
    figure: Any = None,
    curves: dict[str, list[tuple[int, float]]] | None = None,
) -> None:
    """Metrics (non-finite ones, e.g. a p-value from one seed, are left out), each method's mean
    learning curve and band (harness.analysis.mean_curves) as metrics over steps, table, figure."""
    c = client()
    now = int(time.time() * 1000)
    metrics = [Metric(k, v, now, 0) for k, v in summary.items() if math.isfinite(v)]
    metrics += [Metric(k, y, now, t) for k, points in (curves or {}).items() for t, y in points if math.isfinite(y)]
    for i in range(0, len(metrics), 1000):  # MLflow's limit per batch
        c.log_batch(parent_run_id, metrics=metrics[i : i + 1000])
    c.log_text(parent_run_id, table_md, "summary.md")
    if figure is not None:
        from harness.plots import close

        c.log_figure(parent_run_id, figure, "summary.png")
        close(figure)
    c.set_terminated(parent_run_id, "FINISHED")


__all__ = [
    "MlflowTrialLogger",
    "ensure_experiment",
    "start_parent_run",
    "log_analysis",
    "log_feasibility_figures",
    "mlflow",
]
