"""`harness train` with ours and the inverse-dynamics baselines: a real trial end to end on the point mass.

The commands run in this test process (``harness.cli.main``), ours on the session's local 2-CPU
Ray: what a separate process adds (its own Ray, exit codes) is tested by the CLI's other tests.
"""

from __future__ import annotations

import json

import pytest

from harness.cli import main
from tests.conftest import run_cli


def train_json(args: list[str], capsys: pytest.CaptureFixture[str]) -> dict:
    """``harness train ARGS --json`` in this process: its JSON object."""
    capsys.readouterr()
    assert main(["train", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.expensive(minutes=0.2)
@pytest.mark.parametrize("method", ["ours", "id_feas", "ral"])
def test_train_with_feasibility_weights(request, harness_home, capsys, method):
    """ours trains its four f-MDPs on a local 2-CPU Ray (two actors of one CPU), at a tenth of
    their budget: that they rank the demonstrators at the full budget is
    test_feasibility_ranking's, and the demo claim's in its ours trials."""
    fmdp = ["--fmdp-steps", "3000"] if method == "ours" else []
    if method == "ours":
        request.getfixturevalue("ray_local")
    out = train_json(["pointmass", "--method", method, "--steps", "400", *fmdp], capsys)
    w = out["mean_weights"]
    assert set(w) == {"rotated", "weak", "fast", "ghost"} and out["env_steps"] >= 400
    assert all(0 <= v <= 1 for v in w.values()) and len(set(w.values())) > 1  # weighed, not uniform
    if method == "id_feas":
        assert min(w["rotated"], w["weak"]) > max(w["fast"], w["ghost"]), w


@pytest.mark.expensive(minutes=0.15)
def test_train_picks_a_backbone_and_reports_the_ceiling(harness_home, capsys):
    """--backbone sac trains the off-policy generator; --json gives the backbone and the
    imitator's ceiling (the point mass's planner) beside the expected return. --draw 1 imitates
    another draw of demonstrations, which the point mass builds on first use."""
    from algos.experts import imitator_ceiling
    from envs import get_setting

    out = train_json(["pointmass", "--method", "oracle", "--backbone", "sac", "--steps", "400", "--draw", "1"], capsys)
    assert out["backbone"] == "sac" and out["env_steps"] >= 400 and out["demo_draw"] == 1
    assert (harness_home / "data" / "pointmass" / "ghost.draw1.npz").is_file()
    assert out["ceiling"] == pytest.approx(imitator_ceiling(get_setting("pointmass")))
    assert out["ceiling"] > 4.0 and out["expected_return"] < out["ceiling"]


def test_an_unknown_backbone_is_one_line_and_exit_2(tmp_path):
    proc = run_cli(["train", "pointmass", "--backbone", "td3"], tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "--backbone" in proc.stderr and "sac" in proc.stderr, proc.stderr
    assert not (tmp_path / "mlruns").exists() and not (tmp_path / "data").exists()


@pytest.mark.expensive(minutes=0.1)
def test_train_with_the_goal_vae(harness_home, capsys):
    """--imitation goal_vae: stage 2 is the goal VAE, its budget in iterations (--steps); the point
    mass defines no success, so the success rate is null."""
    out = train_json(["pointmass", "--method", "oracle", "--imitation", "goal_vae", "--steps", "3"], capsys)
    assert out["imitation"] == "goal_vae" and out["env_steps"] == 3 and out["success_rate"] is None
    assert [s for s, _ in out["curve"]] == [0, 3]


def test_a_sail_trial_reports_its_evaluations_and_final_result(tmp_path):
    """The sail method through the harness's trial (the function a sweep's Tune trials run): uniform
    weights, SAIL's stage 2, every evaluation reported, then one final result."""
    from harness.config import Resources, make_trial_config
    from harness.results import ENV_STEPS, TrialResult
    from harness.trial import run_trial

    tiny = {"steps": 900, "batch_steps": 300, "warmup_steps": 300, "pretrain_epochs": 2, "prior_epochs": 2}
    tiny |= {"bc_warmup_epochs": 2, "eval_every": 1, "eval_episodes": 1, "critic_batch": 256, "epochs": 1}
    cfg = make_trial_config({"setting": "pointmass", "method": "sail", "sail": tiny})
    reports = []
    final = run_trial(cfg, tmp_path / "data", Resources(), reports.append)
    result = TrialResult.from_metrics(final)
    assert set(result.mean_weights.values()) == {1.0} and result.env_steps >= 900
    assert [r[ENV_STEPS] for r in reports[:-1]] == [s for s, _ in result.curve[:-1]]  # each evaluation, then the final
    assert [s for s, _ in result.curve] == [0, 300, 600, 900]  # start, after the warm-up, each iteration


def test_a_dcc_trial_reports_its_evaluations_and_final_result(tmp_path):
    """The dcc method through the harness's trial: uniform weights, DCC's stage 2, the untranslated
    cloned policy at step 0, then one evaluation per epoch of the action maps, then the final."""
    from harness.config import Resources, make_trial_config
    from harness.results import ENV_STEPS, TrialResult
    from harness.trial import run_trial

    tiny = {"random_episodes": 2, "steps_per_epoch": 20, "pretrain_epochs": 1, "epochs": 2, "eval_episodes": 1}
    cfg = make_trial_config({"setting": "pointmass", "method": "dcc", "dcc": tiny})
    reports = []
    final = run_trial(cfg, tmp_path / "data", Resources(), reports.append)
    result = TrialResult.from_metrics(final)
    assert set(result.mean_weights.values()) == {1.0}
    assert [r[ENV_STEPS] for r in reports[:-1]] == [s for s, _ in result.curve[:-1]]
    assert [s for s, _ in result.curve] == [0, 20, 40]
