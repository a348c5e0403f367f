"""A sweep with `extends`: its trials go on from another sweep's finished trials instead of
training their first steps again (real Ray, Tune, MLflow and SAC on the point mass)."""

from __future__ import annotations

import copy
import csv
import json
import re
import shutil

import numpy as np
import pytest
from mlflow.tracking import MlflowClient

from algos.gaifo import CHECKPOINT_REPLAY
from algos.imitation import read_state
from harness import paths
from harness.config import sweep_spec_from_dict
from harness.errors import UsageError
from harness.report import build_report
from harness.results import ENV_STEPS, TAG_EXTENDS, load_results
from harness.sweep import PROGRESS_DIR, _same_spec, run_sweep, sweep_dir
from harness.trial import FINAL_CHECKPOINT, trial_key

SHORT = {
    "experiment": "short",
    "base": {
        "setting": "pointmass",
        "method": "oracle",
        "gaifo": {
            "backbone": "sac",
            "steps": 600,
            "batch_steps": 100,
            "eval_every": 1,
            "eval_episodes": 2,
            "sac": {"learning_starts": 100, "buffer_size": 1000, "batch_size": 32},
        },
    },
    "grid": {"seed": [0]},
}


def _trial(spec: dict) -> dict:
    return sweep_spec_from_dict(spec).trials()[0].model_dump(mode="json")


def _longer(steps: int, **changes) -> dict:
    spec = copy.deepcopy(SHORT)
    spec["experiment"] = "long"
    spec["extends"] = ["short"]
    spec["base"]["gaifo"]["steps"] = steps
    for key, value in changes.items():
        spec["base"]["gaifo"][key] = value
    return spec


@pytest.mark.expensive(minutes=0.4)
def test_an_extended_trial_goes_on_from_the_shorter_trials_last_checkpoint(ray_local, harness_home):
    (short,), _, _ = run_sweep(sweep_spec_from_dict(SHORT), verbose=0)
    key = trial_key(_trial(SHORT))
    # the finished trial keeps its whole last checkpoint, replay buffer included, beside its done
    # marker, and no progress folder; its MLflow artifact leaves the replay buffer out
    final = sweep_dir("short") / "harness-done" / f"{key}{FINAL_CHECKPOINT}"
    assert (final / CHECKPOINT_REPLAY).is_file() and int(read_state(final)["num_timesteps"]) == 600
    assert not list((sweep_dir("short") / PROGRESS_DIR).glob("*"))
    client = MlflowClient(paths.tracking_uri())
    run = next(
        r
        for r in client.search_runs([client.get_experiment_by_name("short").experiment_id])
        if r.data.tags.get("role") != "analysis"
    )
    assert {a.path for a in client.list_artifacts(run.info.run_id, "checkpoint")} == {
        "checkpoint/generator.zip",
        "checkpoint/discriminator.pt",
    }

    # Refused before anything is written: no source, a budget no larger, a decaying step size,
    # another seed (the message names the field that differs)
    for spec, message in [
        ({**_longer(1200), "extends": ["nope"]}, "no sweep 'nope'"),
        (_longer(600), "no more than the 600"),
        (_longer(1200, step_decay=0.5), "step_decay 0.5"),
        ({**_longer(1200), "grid": {"seed": [1]}}, "the nearest differs in seed (0 there, 1 here)"),
    ]:
        with pytest.raises(UsageError, match=re.escape(message)):
            run_sweep(sweep_spec_from_dict(spec), verbose=0)
    assert client.get_experiment_by_name("long") is None and not sweep_dir("long").exists()

    # A sweep of an earlier version kept the replay buffer only in the finished trial's progress
    # folder: the extension reads it there; with neither, it is refused
    progress = sweep_dir("short") / PROGRESS_DIR / key
    shutil.copytree(final, progress)
    (final / CHECKPOINT_REPLAY).unlink()
    progress.rename(progress.with_name("elsewhere"))
    with pytest.raises(
        UsageError, match="kept no readable checkpoint with its replay buffer of trial pointmass oracle seed 0"
    ):
        run_sweep(sweep_spec_from_dict(_longer(1200)), verbose=0)
    progress.with_name("elsewhere").rename(progress)

    (longer,), _, _ = run_sweep(sweep_spec_from_dict(_longer(1200)), verbose=0, write_results=True)
    # its curve is the short trial's, then the evaluations after 600 steps up to its own budget
    assert longer.curve[: len(short.curve)] == short.curve and longer.curve[-1][0] == 1200
    assert [s for s, _ in longer.curve] == list(range(0, 1300, 100))
    # it trained only the steps after 600: the first result it reported came after them
    (trial_dir,) = [d for d in sweep_dir("long").iterdir() if d.is_dir() and (d / "progress.csv").exists()]
    with open(trial_dir / "progress.csv") as f:
        reported = [int(float(row[ENV_STEPS])) for row in csv.DictReader(f)]
    assert reported[0] == 700 and reported[-1] == 1200
    # with the source's replay buffer: its 600 transitions and the 600 new ones fill the 1000 slots
    with np.load(
        sweep_dir("long") / "harness-done" / f"{trial_key(_trial(_longer(1200)))}{FINAL_CHECKPOINT}" / CHECKPOINT_REPLAY
    ) as replay:
        assert bool(replay["full"])
    # the MLflow run says where it went on from and holds every evaluation, the source's too
    long_id = client.get_experiment_by_name("long").experiment_id
    runs = [r for r in client.search_runs([long_id]) if r.data.tags.get("role") != "analysis"]
    (analysis,) = [r for r in client.search_runs([long_id]) if r.data.tags.get("role") == "analysis"]
    assert analysis.data.tags[TAG_EXTENDS] == "short"
    assert runs[0].data.tags[TAG_EXTENDS] == f"short/{key}@600"
    history = sorted((m.step, m.value) for m in client.get_metric_history(runs[0].info.run_id, "eval/return"))
    assert [(s, pytest.approx(r)) for s, r in longer.curve] == history
    file = paths.ROOT / "results" / "long" / "trials.json"
    assert json.loads(file.read_text())["trials"][0]["extended_from"] == {
        "experiment": "short",
        "trial": key,
        "steps": 600,
    }
    assert load_results(file)[1][0].curve == longer.curve
    # the report says so, from the MLflow store and from the results file alike
    said = "1 of the 1 trials went on from the finished trials of `short` at 600 steps (`extends`)"
    assert said in build_report("long").markdown and said in build_report(str(file)).markdown
    # --resume needs its sources no more: the trials have their own checkpoints, the sweep's state
    # the sources' records
    shutil.rmtree(sweep_dir("short"))
    (again,), _, _ = run_sweep(sweep_spec_from_dict(_longer(1200)), verbose=0, resume=True, write_results=True)
    assert again.curve == longer.curve
    assert json.loads(file.read_text())["trials"][0]["extended_from"]["experiment"] == "short"


def test_a_field_added_to_the_spec_at_its_default_leaves_an_interrupted_sweep_resumable():
    spec = sweep_spec_from_dict(SHORT)
    saved = spec.model_dump(mode="json")
    del saved["extends"]  # a state saved before the field existed
    assert _same_spec(saved, spec)
    assert not _same_spec(saved, sweep_spec_from_dict({**SHORT, "extends": ["other"]}))
    assert not _same_spec({**saved, "description": "another"}, spec)
    # one added inside a section, likewise
    inner = spec.model_dump(mode="json")
    del inner["resources"]["reuse_processes"]
    assert _same_spec(inner, spec)
    assert not _same_spec(inner, sweep_spec_from_dict({**SHORT, "resources": {"reuse_processes": False}}))
    assert not _same_spec({**inner, "resources": {**inner["resources"], "trial_cpus": 7.0}}, spec)
    assert not _same_spec({**inner, "resources": {**inner["resources"], "gone": 1}}, spec)


def test_extends_is_refused_in_a_search_and_on_its_own_experiment():
    search = {k: v for k, v in SHORT.items() if k != "grid"}
    search["search"] = {"space": {"gaifo.sac.tau": {"type": "uniform", "low": 0.001, "high": 0.01}}, "num_samples": 2}
    with pytest.raises(UsageError, match="an Optuna search samples its own"):
        sweep_spec_from_dict({**search, "extends": ["short"]})
    with pytest.raises(UsageError, match="the sweep's own experiment"):
        sweep_spec_from_dict({**SHORT, "extends": ["short"]})
