"""A real sweep: local Ray (2 CPUs), Tune trials with f-MDP actors, MLflow on sqlite in tmp."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from algos.imitation import read_state
from harness import paths
from harness.config import flatten, sweep_spec_from_dict
from harness.sweep import imitator_expert_returns, run_sweep
from harness.tracking import EXPERIMENT_KIND, MODEL_TRAINING

TINY = {
    "fmdp": {"steps": 400, "batch_steps": 200, "n_envs": 2},
    "gaifo": {"steps": 400, "batch_steps": 200, "n_envs": 2, "eval_every": 1, "eval_episodes": 2},
}


@pytest.mark.expensive
def test_two_trial_sweep_gives_two_mlflow_runs_with_params_and_return(ray_local, harness_home):
    spec = sweep_spec_from_dict(
        {
            "experiment": "tiny",
            "base": {"setting": "pointmass", "seed": 3, **TINY},
            "grid": {"method": ["ours", "gail"]},
        }
    )
    outcomes, metrics, table = run_sweep(spec, verbose=0, write_results=True)
    assert sorted(o.method for o in outcomes) == ["gail", "ours"]
    assert metrics["summary/trials_failed"] == 0

    client = MlflowClient(paths.tracking_uri())
    assert paths.tracking_uri().startswith(f"sqlite:///{harness_home}")
    exp = client.get_experiment_by_name("tiny")
    assert exp.tags[EXPERIMENT_KIND] == MODEL_TRAINING  # the UI opens it on its runs
    runs = client.search_runs([exp.experiment_id])
    parent = [r for r in runs if r.data.tags.get("role") == "analysis"]
    children = [r for r in runs if r.data.tags.get("role") != "analysis"]
    assert len(parent) == 1 and len(children) == 2
    from harness.provenance import git_commit

    for run in children:
        assert run.info.status == "FINISHED"
        assert run.data.tags["git_commit"] == git_commit() and len(run.data.tags["demonstrations_sha256"]) == 64
        inputs = {d.dataset.name: d.dataset for d in run.inputs.dataset_inputs}
        assert set(inputs) == {f"pointmass/{d}" for d in ("rotated", "weak", "fast", "ghost")}
        assert json.loads(inputs["pointmass/ghost"].profile)["trajectories"] == 100
        assert run.data.tags["mlflow.parentRunId"] == parent[0].info.run_id
        params = run.data.params
        assert params["setting"] == "pointmass" and params["seed"] == "3"
        assert params["method"] in {"ours", "gail"}
        # the params are exactly the fields the run's method reads; the whole config is a tag
        full = json.loads(run.data.tags["trial_config"])
        assert full["fmdp"]["steps"] == 400 and full["gaifo"]["steps"] == 400
        sections = {"setting", "method", "seed", "demo_percentage", "demo_draw", "imitation", "gaifo"}
        if params["method"] == "ours":
            sections |= {"fmdp", "weights"}
        assert set(params) == set(flatten({k: v for k, v in full.items() if k in sections}))
        assert params["gaifo.steps"] == "400"
        history = client.get_metric_history(run.info.run_id, "eval/return")
        assert len(history) >= 2 and history[-1].step == 400
        # the discriminator's diagnostics beside every evaluation after the first, the last included
        accuracy = client.get_metric_history(run.info.run_id, "train/disc_accuracy")
        assert [m.step for m in accuracy] == [m.step for m in history][1:]
        assert all(0 <= m.value <= 1 for m in accuracy)
        # the trained policy, its observation statistics and discriminator: the run's last checkpoint
        saved = {a.path for a in client.list_artifacts(run.info.run_id, "checkpoint")}
        assert saved == {"checkpoint/generator.zip", "checkpoint/discriminator.pt"}
        state = read_state(Path(client.download_artifacts(run.info.run_id, "checkpoint")))
        assert [tuple(c) for c in state["curve"]] == [(m.step, m.value) for m in history]
        assert {f"feasibility/{d}/mean_weight" for d in ("rotated", "weak", "fast", "ghost")} <= set(run.data.metrics)
        art = json.loads(open(client.download_artifacts(run.info.run_id, "feasibility.json")).read())
        assert set(art["weights"]) == {"rotated", "weak", "fast", "ghost"}
        if params["method"] == "ours":
            assert len(art["distances"]["ghost"]) == 100
            assert max(max(w) for w in art["weights"].values()) == 1.0  # C = -min D
            pngs = {a.path for a in client.list_artifacts(run.info.run_id, "feasibility")}
            assert pngs == {"feasibility/weights_histogram.png"} | {
                f"feasibility/rollout_{d}.png" for d in ("rotated", "weak", "fast", "ghost")
            }
            for path in pngs:
                with open(client.download_artifacts(run.info.run_id, path), "rb") as f:
                    assert f.read(8) == b"\x89PNG\r\n\x1a\n"
            ex = art["fmdp"]["ghost"]
            assert len(ex["example_rollout"]) == len(ex["example_demo"]) >= 2
            assert run.data.metrics["feasibility/fmdp_trained"] == 4
    analysis = parent[0].data.metrics
    for run in children:  # the parent row charts each method's mean curve (one seed: the curve itself)
        method = run.data.params["method"]
        own = [(m.step, m.value) for m in client.get_metric_history(run.info.run_id, "eval/return")]
        for band in ("mean", "lower", "upper"):
            logged = client.get_metric_history(parent[0].info.run_id, f"curve/{method}/{band}")
            assert sorted((m.step, m.value) for m in logged) == sorted(own)
    assert analysis["summary/ours/return_mean"] == next(o.final_return for o in outcomes if o.method == "ours")
    # one seed per method: no Welch test is possible, so no p-value is logged (not a fake one)
    assert "stats/p_value/ours_vs_gail" not in analysis
    assert "| ours |" in table

    # the committed results file gives the same report as the MLflow store it came from
    from harness.report import build_report

    results = harness_home / "results" / "tiny"
    body = json.loads((results / "trials.json").read_text())
    assert body["git_commit"] == parent[0].data.tags["git_commit"] == git_commit()
    assert set(body["demonstrations"]["pointmass"]) == {"rotated", "weak", "fast", "ghost"}
    assert inputs["pointmass/ghost"].digest == body["demonstrations"]["pointmass"]["ghost"][:32]
    assert [t["trial"]["method"] for t in body["trials"]] == ["gail", "ours"] and body["complete"] is True
    assert [t["git_commit"] for t in body["trials"]] == [git_commit()] * 2  # the code that finished each
    from_mlflow, from_file = build_report("tiny"), build_report(str(results))
    assert from_file.parent_run_id is None and "commit" in from_file.markdown.splitlines()[2]
    tables = from_mlflow.markdown.split("## Returns", 1)[1]
    assert tables == from_file.markdown.split("## Returns", 1)[1]
    assert "| pointmass | default | ours | 1 |" in tables
    # the ceiling the sweep recorded, the same from the analysis run and from the file
    assert body["ceilings"] == {"pointmass": analysis["summary/pointmass/imitator_expert_return"]}
    assert "share of the ceiling" in tables and "pointmass 4.2" in tables and "(recorded by its sweep)" in tables
    assert [r.curve for r in from_mlflow.runs] == [r.curve for r in from_file.runs]
    # the discriminator's diagnostics over training, the same from the store and from the file
    assert [r.training for r in from_mlflow.runs] == [r.training for r in from_file.runs]
    for r in from_file.runs:
        assert [s for s, _ in r.training["disc_accuracy"]] == [s for s, _ in r.curve][1:]
    assert "discriminator.png" in from_file.figures and "## The discriminator" in tables


@pytest.mark.expensive(minutes=0.9)
def test_eight_trials_at_once_log_every_evaluation_to_one_sqlite_store(ray_local, harness_home):
    """Eight trials run at the same time (fractional CPUs) and their results reach the one
    sqlite store through the driver: every run FINISHED with each evaluation once, no failure,
    no lock error in the sweep's log."""
    spec = sweep_spec_from_dict(
        {
            "experiment": "eight",
            "base": {"setting": "pointmass", "method": "gail", "gaifo": {**TINY["gaifo"], "steps": 1200}},
            "grid": {"seed": list(range(8))},
            "resources": {"trial_cpus": 0.2, "actor_cpus": 0.01, "max_actors": 1},
        }
    )
    outcomes, metrics, _ = run_sweep(spec, verbose=0)
    assert len(outcomes) == 8 and metrics["summary/trials_failed"] == 0
    client = MlflowClient(paths.tracking_uri())
    exp = client.get_experiment_by_name("eight")
    runs = [r for r in client.search_runs([exp.experiment_id]) if r.data.tags.get("role") != "analysis"]
    assert len(runs) == 8 and sorted(int(r.data.params["seed"]) for r in runs) == list(range(8))
    for r in runs:
        assert r.info.status == "FINISHED"
        assert [m.step for m in client.get_metric_history(r.info.run_id, "eval/return")] == list(range(0, 1201, 200))
    # they ran at the same time: every run started before any ended
    assert max(r.info.start_time for r in runs) < min(r.info.end_time for r in runs)
    logs = list((harness_home / "logs").glob("sweep-eight-*.log"))
    assert not any("database is locked" in f.read_text() for f in logs)


def test_a_sweep_that_fails_closes_its_analysis_run_as_failed(ray_local, harness_home, monkeypatch):
    """An error after the analysis run was created (here injected into the analysis) leaves it
    FAILED, not RUNNING for ever."""
    import harness.sweep

    def broken(*args, **kwargs):
        raise RuntimeError("the analysis broke")

    monkeypatch.setattr(harness.sweep, "summarise", broken)
    spec = sweep_spec_from_dict(
        {"experiment": "broken", "base": {"setting": "pointmass", "method": "gail", **TINY}, "grid": {"seed": [0]}}
    )
    with pytest.raises(RuntimeError, match="the analysis broke"):
        run_sweep(spec, verbose=0)
    client = MlflowClient(paths.tracking_uri())
    runs = client.search_runs([client.get_experiment_by_name("broken").experiment_id])
    assert [r.info.status for r in runs if r.data.tags.get("role") == "analysis"] == ["FAILED"]


def test_a_setting_whose_imitator_has_no_expert_is_named_in_the_analysis_table(monkeypatch, tmp_path):
    monkeypatch.setattr(paths, "ROOT", tmp_path)  # a harness home with no experts folder
    ceilings, lines = imitator_expert_returns(["hopper", "pointmass"])
    assert set(ceilings) == {"pointmass"}  # the point mass's ceiling is its planner's, not an expert's
    assert "Ceiling on pointmass:" in lines and "No ceiling for hopper: the experts folder" in lines
    ceilings, lines = imitator_expert_returns(["pointmass"])
    assert "No ceiling" not in lines


def test_the_results_writer_adds_each_finished_trial_to_what_the_file_held(harness_home):
    """``--results`` while a sweep runs (harness.sweep.ResultsWriter, fed Tune's trials): each
    trial that finishes joins the trials the same sweep wrote before (a resumed one's), the file
    marked incomplete; a trial the scheduler stopped before its budget is left out; a new sweep of
    the experiment starts the file afresh."""
    from types import SimpleNamespace

    from harness.results import load_results, unfinished_entries, write_sweep_results
    from harness.sweep import ResultsWriter

    def final(ret: float) -> dict:
        return {"eval/final_return": ret, "eval/best_return": ret, "env_steps": 100, "weights_json": "{}"}

    seed0, seed1, seed2 = ({"setting": "pointmass", "method": "gail", "seed": k} for k in range(3))
    provenance = {"git_commit": "abc"}
    write_sweep_results("live", "a live sweep", [(seed0, final(1.0))], "", provenance, {"pointmass": 4.2}, False, "p1")
    writer = ResultsWriter("live", "a live sweep", provenance, {"pointmass": 4.2}, "p1")  # the same sweep, resumed
    writer.on_trial_complete(0, [], SimpleNamespace(config={"trial": seed1}, last_result=final(2.0)))
    stopped = {"eval/return": 0.5, "env_steps": 50}  # ended by ASHA: no final return
    writer.on_trial_complete(0, [], SimpleNamespace(config={"trial": seed2}, last_result=stopped))
    header, records = load_results(paths.ROOT / "results" / "live")
    assert header["complete"] is False and header["ceilings"] == {"pointmass": 4.2}
    assert sorted((r.seed, r.final_return) for r in records) == [(0, 1.0), (1, 2.0)]
    writer.on_trial_complete(0, [], SimpleNamespace(config={"trial": seed0}, last_result=final(1.0)))  # a replay
    assert sorted(r.seed for r in load_results(paths.ROOT / "results" / "live")[1]) == [0, 1]
    fresh = ResultsWriter("live", "a live sweep", provenance, {"pointmass": 4.2}, "p2")  # a new sweep of it
    fresh.on_trial_complete(0, [], SimpleNamespace(config={"trial": seed2}, last_result=final(3.0)))
    assert [r.seed for r in load_results(paths.ROOT / "results" / "live")[1]] == [2]
    assert unfinished_entries("live", "p1") == []
