"""A sweep on a Ray cluster of several nodes that loses one: a head and two worker nodes
(``ray.cluster_utils.Cluster``), all on 127.0.0.1 inside network and PID namespaces of the test's
own (tests/harness/multinode_cluster.py), one worker removed mid-sweep. Skipped where this
process may not create namespaces (``unshare`` needs root or user namespaces)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mlflow.tracking import MlflowClient

from harness.cache import FmdpCache
from tests.conftest import cli_env, seed_pointmass_demos, seed_store

HERE = Path(__file__).resolve().parent
UNSHARE = ["unshare", "--net", "--pid", "--fork", "--mount-proc", "--kill-child"]


def _can_unshare() -> bool:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return False
    probe = subprocess.run([*UNSHARE, "ip", "link", "set", "lo", "up"], capture_output=True, timeout=30)
    return probe.returncode == 0


pytestmark = pytest.mark.skipif(not _can_unshare(), reason="cannot create network and PID namespaces here")

STEPS, EVERY = 2400, 200
SPEC = {
    "experiment": "multinode",
    "base": {
        "setting": "pointmass",
        "fmdp": {"steps": 400, "batch_steps": 200, "n_envs": 2},
        "gaifo": {"steps": STEPS, "batch_steps": EVERY, "n_envs": 2, "eval_every": 1, "eval_episodes": 2},
    },
    "grid": {"method": ["ours", "gail"], "seed": [0, 1]},
    "resources": {"max_failures": 2},  # one trial costs 1 CPU: each worker node holds one
}


@pytest.mark.expensive(minutes=1.5)
def test_a_sweep_spreads_over_the_nodes_and_survives_losing_one(tmp_path: Path):
    seed_pointmass_demos(seed_store(tmp_path) / "data")
    spec_file = tmp_path / "multinode.yaml"
    spec_file.write_text(yaml.safe_dump(SPEC))
    env = cli_env(tmp_path)
    env.pop("RAY_ADDRESS")
    done = subprocess.run(
        [*UNSHARE, sys.executable, str(HERE / "multinode_cluster.py"), str(spec_file), "--after", "2"],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    err = (tmp_path / "driver.err").read_text()[-3000:] if (tmp_path / "driver.err").exists() else ""
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:] + err
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    # a worker went while two trials were running, one on each: the sweep still ended cleanly
    assert seen["removed"], seen
    assert seen["address"].startswith("127.0.0.1:"), seen
    assert seen["driver_exit"] == 0, err
    assert "RETRYING " in err, err  # the progress lines say so
    summary = json.loads(seen["json"])["summary"]
    assert summary["summary/trials_failed"] == 0, summary

    client = MlflowClient(f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}")
    exp = client.get_experiment_by_name("multinode")
    runs = [r for r in client.search_runs([exp.experiment_id]) if r.data.tags.get("role") != "analysis"]
    # exactly one FINISHED run per trial, each evaluation logged once and none missing
    assert sorted((r.data.params["method"], r.data.params["seed"]) for r in runs) == sorted(
        (m, str(s)) for m in ("ours", "gail") for s in (0, 1)
    )
    assert all(r.info.status == "FINISHED" for r in runs)
    for r in runs:
        assert [m.step for m in client.get_metric_history(r.info.run_id, "eval/return")] == list(
            range(0, STEPS + 1, EVERY)
        ), r.data.params
    # the trial that lost its node was retried on the other from its checkpoint, into its run
    resumed = [r for r in runs if int(r.data.tags.get("resumed_at_step", "0")) > 0]
    assert resumed, [r.data.tags for r in runs]
    # the f-MDP cache trained each key once, the retried trial's included
    keys = [t["key"] for t in FmdpCache(tmp_path / "fmdp-cache").trainings()]
    assert keys and len(keys) == len(set(keys)), keys
