"""The demo's claim, run for real: on the point mass's held-out seeds 100-102 (no design choice saw
them), ours beats gail on expected return and stage 1 weighs both feasible demonstrators above both
infeasible ones in every trial."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from mlflow.tracking import MlflowClient
from scipy import stats

from harness import paths
from harness.cli import DEMO_SPEC, main
from harness.config import sweep_spec_from_dict
from harness.sweep import run_sweep


@pytest.mark.expensive(minutes=7)
@pytest.mark.timeout(1800)  # about 4 minutes on 2 idle cores, 7 beside make test's other worker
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

    # `harness report demo`: its tables are the runs' numbers, its plots are images
    out = harness_home / "report"
    assert main(["report", "demo", "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    runs = [r for r in client.search_runs([exp.experiment_id]) if r.data.tags.get("role") != "analysis"]
    returns = {
        m: [r.data.metrics["eval/final_return"] for r in runs if r.data.params["method"] == m] for m in ("ours", "gail")
    }
    for method, x in returns.items():
        assert len(x) == 3
        row = f"| pointmass | default | {method} | 3 | {np.mean(x):.2f} +- {np.std(x, ddof=1):.2f} |"
        assert row in md, (row, md)
    p = stats.ttest_ind(returns["ours"], returns["gail"], equal_var=False).pvalue
    assert f"| pointmass | default | gail | {p:.3g} | {p:.3g} |" in md  # one comparison: Holm = raw
    assert "| pointmass | default | gail | " in md.split("over the budget")[1]  # the budget section
    figures = ("learning_curves.png", "returns.png", "weights.png", "budget.png", "discriminator.png")
    for name in figures:
        image = plt.imread(out / name)
        assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
        assert f"]({name})" in md
    logged = {a.path for a in client.list_artifacts(parent.info.run_id, "report")}
    assert logged == {f"report/{n}" for n in ("report.md", *figures)}
