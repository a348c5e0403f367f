"""Optuna search, ASHA early stopping and spec profiles, on real Tune trials and MLflow."""

from __future__ import annotations

import json

import pytest
from mlflow.tracking import MlflowClient

from harness import paths
from harness.config import sweep_spec_from_dict
from harness.errors import UsageError
from harness.sweep import SWEEP_STATE, _check_resumable, run_sweep, sweep_dir

TINY = {
    "fmdp": {"steps": 400, "batch_steps": 200, "n_envs": 2},
    "gaifo": {"steps": 400, "batch_steps": 200, "n_envs": 2, "eval_every": 1, "eval_episodes": 2},
}


def _trial_runs(name: str) -> list:
    client = MlflowClient(paths.tracking_uri())
    exp = client.get_experiment_by_name(name)
    return [r for r in client.search_runs([exp.experiment_id]) if r.data.tags.get("role") != "analysis"]


@pytest.mark.expensive(minutes=0.45)
def test_optuna_search_samples_the_knob_within_its_bounds(ray_local, harness_home):
    spec = sweep_spec_from_dict(
        {
            "experiment": "optuna",
            "base": {"setting": "pointmass", "method": "ours", **TINY},
            "search": {
                "space": {"weights.sigma": {"type": "loguniform", "low": 0.5, "high": 50.0}},
                "num_samples": 3,
                "max_concurrent": 2,
            },
        }
    )
    outcomes, metrics, _ = run_sweep(spec, verbose=0)
    assert len(outcomes) == 3 and metrics["summary/trials_failed"] == 0
    runs = _trial_runs("optuna")
    sigmas = [float(r.data.params["weights.sigma"]) for r in runs]
    assert len(runs) == 3 and len(set(sigmas)) == 3
    assert all(0.5 <= s <= 50.0 for s in sigmas)
    # every sample shares stage 1 (same seed, same f-MDP options): the cache trains it once
    assert sum(r.data.metrics["feasibility/fmdp_trained"] for r in runs) == 4

    # its state holds the base at the knob's bounds as this version resolves it: a version that
    # resolves it otherwise (here, one without a field since added) cannot resume the search
    state_file = sweep_dir("optuna") / SWEEP_STATE
    state = json.loads(state_file.read_text())
    assert [t["weights"]["sigma"] for t in state["trials"]] == [0.5, 50.0]
    _check_resumable(spec, spec.trials())  # the same version: not refused
    for t in state["trials"]:
        del t["gaifo"]["step_decay_of"]
    state_file.write_text(json.dumps(state))
    with pytest.raises(UsageError, match="resolves the trials of 'optuna' differently.*gaifo.step_decay_of"):
        _check_resumable(spec, spec.trials())


@pytest.mark.expensive(minutes=0.3)
def test_asha_stops_trials_only_at_its_rungs(ray_local, harness_home):
    gaifo = {**TINY["gaifo"], "steps": 1600}
    spec = sweep_spec_from_dict(
        {
            "experiment": "asha",
            "base": {"setting": "pointmass", "method": "gail", "gaifo": gaifo},
            "grid": {"seed": [0, 1, 2, 3, 4, 5]},
            "scheduler": {"type": "asha", "grace_steps": 200, "reduction_factor": 2},
        }
    )
    outcomes, metrics, _ = run_sweep(spec, verbose=0)
    stopped = int(metrics["summary/trials_stopped_early"])
    assert metrics["summary/trials_failed"] == 0 and len(outcomes) + stopped == 6
    client = MlflowClient(paths.tracking_uri())
    ends = sorted(client.get_metric_history(r.info.run_id, "eval/return")[-1].step for r in _trial_runs("asha"))
    assert ends.count(1600) == len(outcomes) >= 1
    assert set(ends) - {1600} <= {200, 400, 800}  # an early stop happens at a rung, nowhere else
    assert stopped == sum(e < 1600 for e in ends)


def test_profile_overlays_the_spec_and_names_its_own_experiment():
    spec = sweep_spec_from_dict(
        {
            "experiment": "paper",
            "base": {"setting": "pointmass", "gaifo": {"steps": 100000, "eval_every": 5}},
            "grid": {"method": ["ours", "gail"], "seed": [0, 1, 2, 3, 4]},
            "profiles": {"local": {"base": {"gaifo": {"steps": 2000}}, "grid": {"method": ["ours"], "seed": [0]}}},
        }
    )
    local = spec.with_profile("local")
    assert local.experiment == "paper-local"
    (trial,) = local.trials()
    assert trial.gaifo.steps == 2000 and trial.gaifo.eval_every == 5  # merged, not replaced
    assert len(spec.trials()) == 10
    with pytest.raises(UsageError, match="no profile 'cluster'"):
        spec.with_profile("cluster")


@pytest.mark.parametrize(
    "extra, message",
    [
        ({"profiles": {"local": {"base": {"weights": {"sigma": -1}}}}}, "profile local: .*weights.sigma"),
        ({"profiles": {"local": {"budget": 3}}}, "profiles.local.budget"),
        ({"search": {"space": {"weights.sigma": {"type": "uniform", "low": 1, "high": 5}}}}, "grid or an Optuna"),
        ({"grid": {}, "search": {"space": {"weights.sigma": {"type": "loguniform", "low": 0, "high": 5}}}}, "low > 0"),
        ({"grid": {}, "search": {"space": {"weights.sigma": {"type": "uniform", "low": -5, "high": -1}}}}, "sigma"),
        ({"scheduler": {"type": "asha", "grace_steps": 0}}, "grace_steps"),
    ],
)
def test_bad_search_scheduler_or_profile_names_the_field(extra, message):
    data = {"experiment": "x", "base": {"setting": "pointmass"}, "grid": {"seed": [0]}, **extra}
    with pytest.raises(UsageError, match=message):
        sweep_spec_from_dict(data)
