"""`harness sweep --resume`: kill a real sweep's driver midway, resume it, count the MLflow runs."""

from __future__ import annotations

import json
import os
import pickle
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml
from mlflow.tracking import MlflowClient

from envs import SETTINGS
from harness.config import make_trial_config
from harness.tracking import MlflowTrialLogger, ensure_experiment
from tests.conftest import cli_env, run_cli, seed_store

SPEC = {
    "experiment": "resume",
    "base": {
        "setting": "pointmass",
        "method": "gail",
        "gaifo": {"steps": 2400, "batch_steps": 200, "n_envs": 2, "eval_every": 1, "eval_episodes": 2},
    },
    "grid": {"seed": [0, 1, 2]},
}


class _Payload:
    """Unpickling this creates the marker file: the proof that a loader ran stored code."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


WARNING_LINE = re.compile(r"^.*\b(?:warn(?:ing)?s?|traceback)\b.*$", re.I | re.M)


def _trial_runs(client: MlflowClient) -> list:
    exp = client.get_experiment_by_name("resume")
    if exp is None:
        return []
    return [r for r in client.search_runs([exp.experiment_id]) if r.data.tags.get("role") != "analysis"]


def _steps(client: MlflowClient, run_id: str, key: str) -> list[int]:
    return [m.step for m in client.get_metric_history(run_id, key)]


def _start_driver(spec_file: Path, home: Path) -> tuple[subprocess.Popen, Path]:
    """``harness sweep SPEC --results`` in a session of its own, its output in ``driver.out``."""
    out = home / "driver.out"
    driver = subprocess.Popen(
        [sys.executable, "-m", "harness.cli", "sweep", str(spec_file), "--results"],
        env=cli_env(home),
        stdout=out.open("w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    return driver, out


def _midway(client: MlflowClient, driver: subprocess.Popen) -> bool:
    """Wait (at most 5 min) until one trial has finished and another is midway, with evaluations;
    False if the driver ended first."""
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and driver.poll() is None:
        time.sleep(0.5)
        try:
            runs = _trial_runs(client)
        except Exception:  # the database is being created
            continue
        finished = [r for r in runs if r.info.status == "FINISHED"]
        midway = [r for r in runs if r.info.status == "RUNNING" and _steps(client, r.info.run_id, "eval/return")]
        if finished and midway:
            return True
    return False


@pytest.mark.expensive(minutes=1.6)
def test_killed_sweep_resumes_without_rerunning_or_duplicating(tmp_path: Path):
    spec_file = tmp_path / "resume.yaml"
    spec_file.write_text(yaml.safe_dump(SPEC))
    built = run_cli(["demos", "build", "pointmass", "--json"], tmp_path)
    assert built.returncode == 0, built.stderr
    rows = json.loads(built.stdout)  # stdout is the JSON alone; progress went to stderr
    setting = SETTINGS["pointmass"]
    assert [(r["demonstrator"], r["feasible"], r["demonstrations"]) for r in rows] == [
        (d.name, d.feasible, d.count) for d in setting.demonstrators
    ]
    assert all(Path(r["path"]).is_file() and r["path"].startswith(str(tmp_path)) for r in rows)
    # it starts Ray in a fresh process: Ray's notices go to the log file, not the terminal
    assert not WARNING_LINE.findall(built.stdout + built.stderr), built.stderr
    client = MlflowClient(f"sqlite:///{seed_store(tmp_path) / 'mlruns' / 'mlflow.db'}")

    # Before anything ran there is nothing to resume: one error line, exit 2.
    nothing = run_cli(["sweep", str(spec_file), "--resume"], tmp_path)
    assert nothing.returncode == 2 and "no interrupted sweep 'resume'" in nothing.stderr

    driver, driver_out = _start_driver(spec_file, tmp_path)
    # Kill the driver (and its local Ray) once one trial has finished and another is midway.
    killed_at: dict[str, tuple[str, list[int]]] = {}
    unclosed: set[str] = set()  # held their final evaluation, but the driver died before closing them
    if _midway(client, driver):
        os.killpg(driver.pid, signal.SIGKILL)
        driver.wait()
        for r in client.search_runs([_trial_runs(client)[0].info.experiment_id]):
            killed_at[r.info.run_id] = (r.info.status, _steps(client, r.info.run_id, "eval/return"))
            if r.info.status == "RUNNING" and "eval/final_return" in r.data.metrics:
                unclosed.add(r.info.run_id)
    assert killed_at, "the sweep ended before it could be killed midway"
    finished_before = {k: v for k, v in killed_at.items() if v[0] == "FINISHED"}
    end_times = {k: client.get_run(k).info.end_time for k in finished_before}
    # --results: the file already holds every trial MLflow shows finished, marked incomplete
    results = tmp_path / "results" / "resume" / "trials.json"
    partial = json.loads(results.read_text())
    seed_of = {k: int(client.get_run(k).data.params["seed"]) for k in {*finished_before, *unclosed}}
    in_file = {t["trial"]["seed"] for t in partial["trials"]}
    assert partial["complete"] is False and partial["experiment"] == "resume"
    assert {seed_of[k] for k in finished_before} <= in_file <= {seed_of[k] for k in {*finished_before, *unclosed}}

    # Whoever can write the shared Tune storage must not run code in the resumed sweep: every
    # pickle Tune left there is replaced by one that would create a marker file if unpickled
    marker = tmp_path / "ran-stored-code"
    pickles = list((tmp_path / "tune" / "resume").rglob("*.pkl"))
    assert pickles, "Tune left no pickle to replace"
    for f in pickles:
        f.write_bytes(pickle.dumps(_Payload(marker)))

    resumed = run_cli(["sweep", str(spec_file), "--resume", "--json", "--results"], tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert not marker.exists()
    # Piped output: progress lines and the table, no warning from Ray, Tune or MLflow (those go
    # to the log files, which hold them: Ray's own notices, Tune's banner)
    for out in (driver_out.read_text(), resumed.stdout + resumed.stderr):
        assert not WARNING_LINE.findall(out), WARNING_LINE.findall(out)
        assert re.search(r"^\[\d+:\d\d\] \d/3 done, \d running, \d pending", out, re.M), out[-2000:]
    out = json.loads(resumed.stdout)  # --json: one object on stdout, the progress lines on stderr
    assert sorted((t["method"], t["seed"]) for t in out["trials"]) == [("gail", 0), ("gail", 1), ("gail", 2)]
    assert "| gail | 3 |" in out["table"] and out["summary"]["summary/trials_failed"] == 0
    final = json.loads(results.read_text())
    assert final["complete"] is True and sorted(t["trial"]["seed"] for t in final["trials"]) == [0, 1, 2]
    for t in partial["trials"]:  # a trial finished before the kill keeps its numbers
        (same,) = [f for f in final["trials"] if f["trial"]["seed"] == t["trial"]["seed"]]
        assert same["final_return"] == t["final_return"] and same["curve"] == t["curve"]
    logs = sorted((tmp_path / "logs").glob("sweep-resume-*.log"))
    assert len(logs) >= 1 and any("Configuration for experiment" in f.read_text() for f in logs)

    runs = _trial_runs(client)
    assert len(runs) == 3  # exactly one MLflow run per trial
    assert sorted(int(r.data.params["seed"]) for r in runs) == [0, 1, 2]
    assert len({r.data.tags["trial_id"] for r in runs}) == 3
    for r in runs:
        assert r.info.status == "FINISHED"
        steps = _steps(client, r.info.run_id, "eval/return")
        before = killed_at.get(r.info.run_id)
        assert steps == list(range(0, 2401, 200)), (steps, before)  # each evaluation once, none missing
        assert len(_steps(client, r.info.run_id, "eval/final_return")) == 1
    for run_id, (_, steps) in finished_before.items():  # finished trials were not run again
        assert client.get_run(run_id).info.end_time == end_times[run_id]
        assert _steps(client, run_id, "eval/return") == steps
    for run_id, (status, steps) in killed_at.items():
        if run_id in unclosed:  # a finished trial: closed on resume, not trained or logged again
            assert _steps(client, run_id, "eval/return") == steps
            assert "resumed_at_step" not in client.get_run(run_id).data.tags
        elif status == "RUNNING" and steps and run_id in {r.info.run_id for r in runs}:
            after = _steps(client, run_id, "eval/return")
            assert after[: len(steps)] == steps
            # continued from its last GAIfO checkpoint (a restart would report step 0 first), which
            # may be ahead of what the killed driver had logged (the gap is filled from it)
            assert int(client.get_run(run_id).data.tags["resumed_at_step"]) > steps[-1]
    parents = [r for r in client.search_runs([runs[0].info.experiment_id]) if r.data.tags.get("role") == "analysis"]
    assert len(parents) == 1 and parents[0].info.status == "FINISHED"
    assert parents[0].data.metrics["summary/trials_failed"] == 0
    assert {r.data.tags["mlflow.parentRunId"] for r in runs} == {parents[0].info.run_id}


def _started_logger(experiment: str) -> tuple[MlflowTrialLogger, SimpleNamespace]:
    """A driver's logger with one point-mass gail trial started in ``experiment``."""
    trial = SimpleNamespace(
        trial_id="t0",
        config={"trial": make_trial_config({"setting": "pointmass", "method": "gail"}).model_dump(mode="json")},
    )
    logger = MlflowTrialLogger(ensure_experiment(experiment), None)
    logger.on_trial_start(0, [], trial)
    return logger, trial


def test_a_resumed_run_gets_the_evaluations_the_killed_driver_never_logged(harness_home: Path):
    """The trial checkpoints before its driver logs: a driver killed in between leaves the run
    without evaluations the checkpoint holds. Resumed, the logger takes them from the curve the
    trial's first result carries (or from the final result's curve), each once."""
    first, trial = _started_logger("gap")
    for step, ret in [(0, 1.0), (200, 2.0)]:
        first.on_trial_result(0, [], trial, {"eval/return": ret, "env_steps": step})
    run_id = first.run_ids["t0"]

    def history() -> list[tuple[int, float]]:
        return sorted((m.step, m.value) for m in first.client.get_metric_history(run_id, "eval/return"))

    # killed after the trial checkpointed at 400 and 600, which the driver never logged; Tune
    # restores the callback from its pickle
    resumed = pickle.loads(pickle.dumps(first))
    resumed.on_trial_start(0, [], trial)
    assert resumed.run_ids["t0"] == run_id
    curve = [[0, 1.0], [200, 2.0], [400, 3.0], [600, 4.0]]
    resumed.on_trial_result(0, [], trial, {"eval/return": 5.0, "env_steps": 800, "resumed_curve": json.dumps(curve)})
    assert history() == [(0, 1.0), (200, 2.0), (400, 3.0), (600, 4.0), (800, 5.0)]
    assert first.client.get_run(run_id).data.tags["resumed_at_step"] == "800"
    resumed.on_trial_result(0, [], trial, {"eval/return": 5.0, "env_steps": 800})  # a repeat is not logged again
    final_curve = [*curve, [800, 5.0], [1000, 6.0], [1200, 7.0]]
    final = {"eval/return": 7.0, "eval/final_return": 7.0, "env_steps": 1200, "done": True}
    final["weights_json"] = json.dumps({"weights": {}, "method": "gail", "curve": final_curve})
    # the evaluation at 1000 never reached the driver: the final result's curve has it
    resumed.on_trial_result(0, [], trial, final)
    assert history() == [tuple(c) for c in final_curve]


def test_a_run_holding_its_final_evaluation_but_never_closed_is_closed_on_resume(harness_home: Path):
    """The driver logs a trial's last result, then dies before Tune reports the trial complete:
    the run stays RUNNING with its final evaluation. Resumed, the trial replays from its done
    marker; the run is closed as FINISHED and gets nothing a second time."""
    first, trial = _started_logger("unclosed")
    final = {"eval/return": 2.0, "eval/final_return": 2.0, "env_steps": 200, "done": True}
    final["weights_json"] = json.dumps({"weights": {}, "method": "gail", "curve": [[0, 1.0], [200, 2.0]]})
    first.on_trial_result(0, [], trial, {"eval/return": 1.0, "env_steps": 0})
    first.on_trial_result(0, [], trial, final)
    run_id = first.run_ids["t0"]
    assert first.client.get_run(run_id).info.status == "RUNNING"  # killed before on_trial_complete

    resumed = pickle.loads(pickle.dumps(first))
    resumed.on_trial_start(0, [], trial)
    assert resumed.client.get_run(run_id).info.status == "FINISHED"
    end_time = resumed.client.get_run(run_id).info.end_time
    resumed.on_trial_result(0, [], trial, {**final, "replayed": True})
    resumed.on_trial_complete(0, [], trial)
    run = resumed.client.get_run(run_id)
    assert run.info.end_time == end_time and "resumed_at_step" not in run.data.tags
    history = resumed.client.get_metric_history(run_id, "eval/return")
    assert [(m.step, m.value) for m in history] == [(0, 1.0), (200, 2.0)]
    assert len(resumed.client.get_metric_history(run_id, "eval/final_return")) == 1


def _trial_processes(session: int) -> list[int]:
    """The Ray worker processes of ``session`` (the driver's) that run a trial: Ray titles each
    worker ``ray::<what it runs>``; a Tune function trainable's is ``ray::ImplicitFunc...``."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            title = (entry / "cmdline").read_bytes().split(b"\0")[0].decode(errors="replace")
            if title.startswith("ray::ImplicitFunc") and os.getsid(int(entry.name)) == session:
                pids.append(int(entry.name))
        except (OSError, ProcessLookupError):
            continue
    return pids


@pytest.mark.expensive(minutes=0.7)
def test_a_killed_trial_worker_is_retried_from_its_checkpoint_into_the_same_run(tmp_path: Path):
    """SIGKILL the trial's worker process (not the driver) midway through GAIfO: Tune retries
    the trial (``resources.max_failures``), it continues from its last progress checkpoint, and
    the sweep ends with one FINISHED run holding each evaluation once."""
    spec = {
        **SPEC,
        "experiment": "resume",
        "base": {**SPEC["base"], "gaifo": {**SPEC["base"]["gaifo"], "steps": 3000}},
        "grid": {"seed": [0]},
        "resources": {"max_failures": 1},
    }
    spec_file = tmp_path / "kill.yaml"
    spec_file.write_text(yaml.safe_dump(spec))
    client = MlflowClient(f"sqlite:///{seed_store(tmp_path) / 'mlruns' / 'mlflow.db'}")
    out = tmp_path / "driver.out"
    driver = subprocess.Popen(
        [sys.executable, "-m", "harness.cli", "sweep", str(spec_file), "--json"],
        env=cli_env(tmp_path),
        stdout=out.open("w"),
        stderr=(tmp_path / "driver.err").open("w"),
        start_new_session=True,
    )
    try:
        killed: list[int] = []
        deadline = time.monotonic() + 300
        while not killed and time.monotonic() < deadline and driver.poll() is None:
            time.sleep(0.5)
            try:
                runs = _trial_runs(client)
            except Exception:  # the database is being created
                continue
            if runs and len(_steps(client, runs[0].info.run_id, "eval/return")) >= 3:
                for pid in _trial_processes(driver.pid):
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
        assert killed, "no trial worker found to kill before the sweep ended"
        logged_before = _steps(client, runs[0].info.run_id, "eval/return")
        assert driver.wait(timeout=300) == 0, (tmp_path / "driver.err").read_text()[-3000:]
    finally:
        if driver.poll() is None:
            os.killpg(driver.pid, signal.SIGKILL)
    result = json.loads(out.read_text())
    assert result["summary"]["summary/trials_failed"] == 0
    runs = _trial_runs(client)
    assert len(runs) == 1 and runs[0].info.status == "FINISHED"
    steps = _steps(client, runs[0].info.run_id, "eval/return")
    assert steps == list(range(0, 3001, 200))  # each evaluation once, none missing
    # continued from a checkpoint at or after the evaluations the driver had logged, not from 0
    assert int(runs[0].data.tags["resumed_at_step"]) > 0 and logged_before == steps[: len(logged_before)]


def test_a_stopped_sweep_closes_its_unfinished_trials_runs_killed(harness_home: Path):
    """Tune ends the experiment without completing a trial (a sweep stopped with Ctrl-C): its run
    is closed KILLED, a finished one stays FINISHED, and a resume sets it RUNNING again."""
    logger, trial = _started_logger("stopped")
    done = SimpleNamespace(trial_id="t1", config=trial.config | {"seed_note": 1})
    logger.run_ids["t1"] = logger.client.create_run(logger.experiment_id).info.run_id
    logger.on_trial_result(0, [], trial, {"eval/return": 1.0, "env_steps": 0})
    logger.client.set_terminated(logger.run_ids["t1"], "FINISHED")
    logger.finished.add("t1")
    logger.on_experiment_end([trial, done])
    assert logger.client.get_run(logger.run_ids["t0"]).info.status == "KILLED"
    assert logger.client.get_run(logger.run_ids["t1"]).info.status == "FINISHED"
    resumed = pickle.loads(pickle.dumps(logger))
    resumed.on_trial_start(0, [], trial)
    assert resumed.client.get_run(resumed.run_ids["t0"]).info.status == "RUNNING"


@pytest.mark.expensive(minutes=1.2)
def test_a_sweep_stopped_with_ctrl_c_is_not_taken_for_its_end(tmp_path: Path):
    """SIGINT to a sweep's driver midway (Ctrl-C, or ``kill -INT``): Tune saves the experiment and
    returns from its run, which is not the sweep's end. The results file keeps the finished trials
    and stays incomplete, the analysis run is closed KILLED with no summary, the command says how
    to go on and exits 130; ``--resume`` then ends the sweep as if it had never stopped."""
    spec_file = tmp_path / "resume.yaml"
    spec_file.write_text(yaml.safe_dump(SPEC))
    client = MlflowClient(f"sqlite:///{seed_store(tmp_path) / 'mlruns' / 'mlflow.db'}")
    driver, driver_out = _start_driver(spec_file, tmp_path)
    try:
        assert _midway(client, driver), "the sweep ended before it could be stopped midway"
        driver.send_signal(signal.SIGINT)
        assert driver.wait(timeout=120) == 128 + signal.SIGINT, driver_out.read_text()[-3000:]
    finally:
        if driver.poll() is None:
            os.killpg(driver.pid, signal.SIGKILL)
            driver.wait()
    runs = _trial_runs(client)
    finished = {int(r.data.params["seed"]) for r in runs if r.info.status == "FINISHED"}
    assert finished and len(finished) < 3
    assert not [r for r in runs if r.info.status == "RUNNING"]  # the unfinished ones closed KILLED
    last = driver_out.read_text().strip().splitlines()[-1]
    assert last == (
        f"harness: sweep 'resume' stopped before its end, {len(finished)} of 3 trials finished; "
        f"results/resume/trials.json holds the finished ones; "
        f"`harness sweep {spec_file} --results --resume` goes on"
    ), last
    results = tmp_path / "results" / "resume" / "trials.json"
    partial = json.loads(results.read_text())
    assert partial["complete"] is False and {t["trial"]["seed"] for t in partial["trials"]} == finished
    (parent,) = [r for r in client.search_runs([runs[0].info.experiment_id]) if r.data.tags.get("role") == "analysis"]
    assert parent.info.status == "KILLED"
    assert not [k for k in parent.data.metrics if k.startswith("summary/")]  # no analysis of a part

    resumed = run_cli(["sweep", str(spec_file), "--resume", "--results"], tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    final = json.loads(results.read_text())
    assert final["complete"] is True and sorted(t["trial"]["seed"] for t in final["trials"]) == [0, 1, 2]
    (parent,) = [r for r in client.search_runs([runs[0].info.experiment_id]) if r.data.tags.get("role") == "analysis"]
    assert parent.info.status == "FINISHED" and parent.data.metrics["summary/trials_failed"] == 0
    assert sorted(r.info.status for r in _trial_runs(client)) == ["FINISHED"] * 3


@pytest.mark.expensive(minutes=1)
def test_a_grid_resumed_without_its_tune_state_runs_only_the_trials_its_results_file_lacks(
    ray_local, harness_home, capsys
):
    """``--resume`` where Tune's state of the sweep is not (another machine, a lost head node),
    only its results file: the trials the file holds are kept as they are, the others run, and the
    file ends complete with all of them. A trial that runs again ends as it did (same config and
    seed), so the resumed file holds what the sweep run through gave. A file that is not this
    spec's, or demonstrations that are not its trials', are refused with one line, nothing written."""
    from harness import paths
    from harness.cli import main
    from harness.config import sweep_spec_from_dict
    from harness.results import TAG_CARRIED
    from harness.sweep import run_sweep

    spec = {**SPEC, "experiment": "carry", "grid": {"seed": [0, 1]}}
    spec["base"] = {**SPEC["base"], "gaifo": {**SPEC["base"]["gaifo"], "steps": 800}}
    spec_file = harness_home / "carry.yaml"
    spec_file.write_text(yaml.safe_dump(spec))
    run_sweep(sweep_spec_from_dict(spec), verbose=0, write_results=True)
    results = harness_home / "results" / "carry" / "trials.json"
    through = json.loads(results.read_text())
    assert [t["trial"]["seed"] for t in through["trials"]] == [0, 1]

    # what a sweep stopped after seed 0 leaves in the checkout, on a machine without its Tune folder
    stopped = {**through, "complete": False, "trials": [dict(through["trials"][0])]}
    del stopped["trials"][0]["git_commit"]  # a file from before trials had their commit: the header's
    tune_folder = harness_home / "tune" / "carry"
    shutil.rmtree(tune_folder)

    def refused(body: dict, needle: str) -> None:
        results.write_text(json.dumps(body))
        assert main(["sweep", str(spec_file), "--resume", "--results"]) == 2
        err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
        assert len(err) == 1 and needle in err[0], err
        assert json.loads(results.read_text()) == body and not tune_folder.exists()

    refused({**stopped, "complete": True}, "nor an unfinished results file")  # that sweep ended
    stranger = {**through["trials"][1], "trial": {**through["trials"][1]["trial"], "seed": 7}}
    refused({**stopped, "trials": [stopped["trials"][0], stranger]}, "not this spec's")
    other = {"pointmass": {**stopped["demonstrations"]["pointmass"], "ghost": "0" * 64}}
    refused({**stopped, "demonstrations": other}, "pointmass/ghost differ")
    refused({**stopped, "trials": through["trials"]}, "nothing is left to run")

    results.write_text(json.dumps(stopped))
    assert main(["sweep", str(spec_file), "--resume", "--results", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert sorted(t["seed"] for t in out["trials"]) == [0, 1] and "| gail | 2 |" in out["table"]
    final = json.loads(results.read_text())
    assert final["complete"] is True and [t["trial"]["seed"] for t in final["trials"]] == [0, 1]
    assert final["trials"][0] == {**stopped["trials"][0], "git_commit": stopped["git_commit"]}
    again, before = final["trials"][1], through["trials"][1]
    assert again["final_return"] == before["final_return"] and again["curve"] == before["curve"]

    client = MlflowClient(paths.tracking_uri())
    exp = client.get_experiment_by_name("carry")
    parents = client.search_runs([exp.experiment_id], "tags.role = 'analysis'", order_by=["start_time DESC"])
    assert parents[0].data.tags[TAG_CARRIED] == f"1 trial of analysis run {through['analysis_run']}"
    assert parents[0].data.metrics["summary/trials_failed"] == 0
    under = client.search_runs([exp.experiment_id], f"tags.mlflow.parentRunId = '{parents[0].info.run_id}'")
    assert [r.data.params["seed"] for r in under] == ["1"]  # the one trial that ran
