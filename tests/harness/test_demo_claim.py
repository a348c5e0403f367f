"""The demo's claim, run for real: on pointmass, ours beats gail on expected return over 3 seeds."""

from __future__ import annotations

import pytest
from mlflow.tracking import MlflowClient

from harness import paths
from harness.cli import DEMO_SPEC
from harness.config import sweep_spec_from_dict
from harness.sweep import run_sweep


@pytest.mark.expensive
def test_demo_sweep_ours_beats_gail(ray_local, harness_home):
    outcomes, metrics, table = run_sweep(sweep_spec_from_dict(DEMO_SPEC), verbose=0)
    assert len(outcomes) == 6 and metrics["summary/trials_failed"] == 0
    assert metrics["summary/ours/return_mean"] > metrics["summary/gail/return_mean"], table
    for o in outcomes:
        if o.method == "ours":
            w = o.mean_weights
            assert min(w["rotated"], w["weak"]) > max(w["fast"], w["ghost"]), (o.seed, w)
    client = MlflowClient(paths.tracking_uri())
    exp = client.get_experiment_by_name("demo")
    (parent,) = client.search_runs([exp.experiment_id], "tags.role = 'analysis'")
    arts = {a.path for a in client.list_artifacts(parent.info.run_id)}
    assert {"summary.md", "summary.png"} <= arts
