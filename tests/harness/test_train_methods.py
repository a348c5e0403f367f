"""`harness train` with the inverse-dynamics baselines: a real trial end to end on the point mass."""

from __future__ import annotations

import json

import pytest

from tests.conftest import run_cli


@pytest.mark.parametrize("method", ["id_feas", "ral"])
def test_train_with_an_inverse_dynamics_baseline(tmp_path, method):
    proc = run_cli(["train", "pointmass", "--method", method, "--steps", "400", "--json"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    w = out["mean_weights"]
    assert set(w) == {"rotated", "weak", "fast", "ghost"} and out["env_steps"] >= 400
    assert all(0 <= v <= 1 for v in w.values())
    if method == "id_feas":
        assert min(w["rotated"], w["weak"]) > max(w["fast"], w["ghost"]), w
