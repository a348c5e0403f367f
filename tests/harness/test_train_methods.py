"""`harness train` with ours and the inverse-dynamics baselines: a real trial end to end on the point mass."""

from __future__ import annotations

import json

import pytest

from tests.conftest import run_cli


@pytest.mark.parametrize("method", ["ours", "id_feas", "ral"])
def test_train_with_feasibility_weights(tmp_path, method):
    """ours trains its four f-MDPs on the CLI's local 2-CPU Ray (two actors of one CPU)."""
    proc = run_cli(["train", "pointmass", "--method", method, "--steps", "400", "--json"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    w = out["mean_weights"]
    assert set(w) == {"rotated", "weak", "fast", "ghost"} and out["env_steps"] >= 400
    assert all(0 <= v <= 1 for v in w.values())
    if method in ("ours", "id_feas"):
        assert min(w["rotated"], w["weak"]) > max(w["fast"], w["ghost"]), w
