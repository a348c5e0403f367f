"""Cluster use for real: a Ray head on 127.0.0.1, an MLflow tracking server, `ray job submit` of a
tiny sweep spec from the repository as the working dir; the runs are found on the server."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
import yaml
from mlflow.tracking import MlflowClient

from harness.localray import LOOPBACK_ENV
from tests.conftest import cli_env, seed_pointmass_demos

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
SPEC = {
    "experiment": "cluster",
    "base": {
        "setting": "pointmass",
        "seed": 0,
        "fmdp": {"steps": 400, "batch_steps": 200, "n_envs": 2},
        "gaifo": {"steps": 400, "batch_steps": 200, "n_envs": 2, "eval_every": 1, "eval_episodes": 2},
    },
    "grid": {"method": ["ours", "gail"]},
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_http(url: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except urllib.error.HTTPError:  # it answers (e.g. 401 under Ray's token authentication)
            return
        except Exception:
            time.sleep(0.5)
    raise TimeoutError(f"{url} did not answer in {timeout} s")


def _stop(proc: subprocess.Popen, group: bool = True) -> None:
    """SIGTERM to the process group, or with ``group`` False to the leader alone, then KILL to the
    group if it has not ended in 30 s. ``ray start --block`` stops its Ray processes in order on
    a SIGTERM of its own in about 3 s; a SIGTERM to each of them at once leaves the GCS waiting
    some 30 s for the raylet it lost."""
    if proc.poll() is None:
        (os.killpg if group else os.kill)(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pass
    try:  # the leader if it is still there, and anything of its group that outlived it
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


@pytest.mark.expensive(minutes=2.6)
def test_ray_job_submit_runs_a_spec_and_its_runs_reach_the_tracking_server(tmp_path: Path):
    seed_pointmass_demos(tmp_path / "data")
    spec_file = tmp_path / "cluster.yaml"
    spec_file.write_text(yaml.safe_dump(SPEC))
    env = cli_env(tmp_path)
    env.pop("RAY_ADDRESS")
    env["PATH"] = f"{BIN}{os.pathsep}{env['PATH']}"
    # Ray's token authentication, with a token of the test's own (not the user's ~/.ray/auth_token)
    env.update({"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)})
    env.update(LOOPBACK_ENV)  # Ray 2.60 would otherwise bind the head to the machine's address
    gcs, dashboard, agent, mlflow_port = _free_port(), _free_port(), _free_port(), _free_port()
    tracking = f"http://127.0.0.1:{mlflow_port}"
    ray_tmp = tempfile.mkdtemp(prefix="ray-")  # short: Ray's socket paths must fit in 107 bytes
    server = subprocess.Popen(
        [sys.executable, "-m", "mlflow", "server", "--host", "127.0.0.1", "--port", str(mlflow_port),
         "--backend-store-uri", f"sqlite:///{tmp_path / 'server.db'}",
         "--artifacts-destination", str(tmp_path / "server-artifacts"), "--workers", "1"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    head = subprocess.Popen(
        [str(BIN / "ray"), "start", "--head", "--block", "--node-ip-address", "127.0.0.1", "--port", str(gcs),
         "--dashboard-host", "127.0.0.1", "--dashboard-port", str(dashboard), "--num-cpus", "2",
         "--dashboard-agent-listen-port", str(agent),
         "--temp-dir", ray_tmp],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    try:
        _wait_http(f"{tracking}/health", 120)
        _wait_http(f"http://127.0.0.1:{dashboard}/api/version", 120)
        job_env = {k: env[k] for k in ("HARNESS_DATA", "HARNESS_TUNE_STORAGE", "HARNESS_FMDP_CACHE")}
        job_env["MLFLOW_TRACKING_URI"] = tracking
        for _ in range(12):  # the head's job agent comes up a little after the dashboard
            submit = subprocess.run(
                [str(BIN / "ray"), "job", "submit", "--address", f"http://127.0.0.1:{dashboard}",
                 "--working-dir", str(REPO), "--runtime-env-json", json.dumps({"env_vars": job_env}),
                 "--", "python", "-m", "harness.cli", "sweep", str(spec_file)],
                env=env, capture_output=True, text=True, timeout=600,
            )  # fmt: skip
            if "No available agent" not in submit.stderr:
                break
            time.sleep(5)
        assert submit.returncode == 0, submit.stdout[-3000:] + submit.stderr[-3000:]
        assert "succeeded" in submit.stdout, submit.stdout[-3000:]

        client = MlflowClient(tracking)
        exp = client.get_experiment_by_name("cluster")
        runs = client.search_runs([exp.experiment_id])
        trial_runs = [r for r in runs if r.data.tags.get("role") != "analysis"]
        (parent,) = [r for r in runs if r.data.tags.get("role") == "analysis"]
        assert sorted(r.data.params["method"] for r in trial_runs) == ["gail", "ours"]
        assert all(r.info.status == "FINISHED" for r in trial_runs)
        assert {r.data.tags["mlflow.parentRunId"] for r in trial_runs} == {parent.info.run_id}
        assert "summary/ours/return_mean" in parent.data.metrics
        # artifacts went through the server to its artifact store, not into the job's working dir
        ours = next(r for r in trial_runs if r.data.params["method"] == "ours")
        assert "feasibility.json" in {a.path for a in client.list_artifacts(ours.info.run_id)}
        assert any((tmp_path / "server-artifacts").rglob("feasibility.json"))
    finally:
        _stop(head, group=False)
        _stop(server)
        shutil.rmtree(ray_tmp, ignore_errors=True)
