"""Run by tests/harness/test_multinode.py inside network and PID namespaces of its own (``unshare
--net --pid --fork --mount-proc``): there the loopback interface is the only one, so Ray's
multi-node mode, which binds every node to the machine's routable address, binds them all to
127.0.0.1 (nothing outside the namespace can reach them), and every process the cluster starts
dies with the namespace.

A head of no CPUs and two worker nodes of one CPU each (``ray.cluster_utils.Cluster``);
``harness sweep SPEC --address HEAD --json`` as a separate driver process. Once two trials run at
once (one on each worker, since each has one CPU) and each has logged ``--after`` evaluations,
one worker node is removed without a graceful stop. The sweep must then go on with the other. Prints
one JSON line: the driver's exit code, its JSON output, what was removed and when."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _evaluations(db: Path) -> list[int]:
    """Evaluations logged so far by each RUNNING trial run (an empty list before the store exists)."""
    import sqlite3

    if not db.exists():
        return []
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as con:
            rows = con.execute(
                "SELECT COUNT(m.step) FROM runs r JOIN metrics m ON m.run_uuid = r.run_uuid "
                "WHERE r.status = 'RUNNING' AND m.key = 'eval/return' GROUP BY r.run_uuid"
            ).fetchall()
    except sqlite3.Error:  # the tables are being created
        return []
    return [int(n) for (n,) in rows]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("spec")
    ap.add_argument("--after", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=400)
    args = ap.parse_args()

    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    from ray.cluster_utils import Cluster

    ray_tmp = tempfile.mkdtemp(prefix="ray-")  # short: Ray's socket paths must fit in 107 bytes
    os.environ["RAY_TMPDIR"] = ray_tmp  # Ray's "current cluster" file too, not the machine's /tmp/ray
    os.makedirs(os.path.join(ray_tmp, "ray"))
    cluster = Cluster(
        initialize_head=True,
        head_node_args={
            "num_cpus": 0,
            "include_dashboard": False,
            "temp_dir": ray_tmp,
            # a removed node is declared dead in about 3 s, not Ray's default of half a minute
            "_system_config": {"health_check_period_ms": 1000, "health_check_failure_threshold": 3},
        },
    )
    workers = [cluster.add_node(num_cpus=1) for _ in range(2)]
    cluster.wait_for_nodes()
    address = cluster.address
    home = Path(os.environ["HARNESS_HOME"])
    db = home / "mlruns" / "mlflow.db"
    out = home / "driver.out"
    driver = subprocess.Popen(
        [sys.executable, "-m", "harness.cli", "sweep", args.spec, "--address", address, "--json"],
        stdout=out.open("w"),
        stderr=(home / "driver.err").open("w"),
    )
    removed: dict[str, object] = {}
    try:
        deadline = time.monotonic() + args.timeout
        while driver.poll() is None and time.monotonic() < deadline:
            time.sleep(0.5)
            running = _evaluations(db)
            if not removed and len(running) >= 2 and min(running) >= args.after:
                cluster.remove_node(workers[1], allow_graceful=False)
                removed = {"evaluations_of_the_running_trials": running, "nodes_left": len(cluster.list_all_nodes())}
        if driver.poll() is None:
            driver.kill()
        code = driver.wait()
    finally:
        cluster.shutdown()
        shutil.rmtree(ray_tmp, ignore_errors=True)
    print(json.dumps({"driver_exit": code, "removed": removed, "address": address, "json": out.read_text()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
