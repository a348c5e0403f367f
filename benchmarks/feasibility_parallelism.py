"""Stage 1 wall time: 4 demonstrators' f-MDPs in parallel Ray actors vs one after another.

Both runs happen in this one process, side by side, on the same demonstrations and options, so
the ratio is meaningful on a shared, noisy machine. Usage:

    .venv/bin/python benchmarks/feasibility_parallelism.py [--setting hopper] [--steps 100000]
        [--repeats 2] [--set FIELD=VALUE ...]

MuJoCo settings need ``harness demos build SETTING`` first. No cache is used: both runs train.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import ray
import torch
import yaml

from algos.pipeline import load_demonstrations, score_demonstrator
from envs import get_setting
from harness import paths
from harness.config import make_trial_config
from harness.localray import init_local
from harness.stages import score_all


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--setting", default="pointmass")
    ap.add_argument("--steps", type=int, default=30_000)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", help="other f-MDP options (YAML values)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    fmdp = {"steps": args.steps}
    for item in args.set:
        field, _, value = item.partition("=")
        fmdp[field] = yaml.safe_load(value)
    cfg = make_trial_config({"setting": args.setting, "fmdp": fmdp})
    setting = get_setting(args.setting)
    if all("route" in d.expert for d in setting.demonstrators):
        with tempfile.TemporaryDirectory() as tmp:
            demos = load_demonstrations(setting, Path(tmp))
    else:
        demos = load_demonstrations(setting, paths.data_dir())
    init_local(2, log_to_driver=False)
    rows = []
    for rep in range(args.repeats):
        t0 = time.perf_counter()
        for k, ds in enumerate(demos.values()):
            score_demonstrator(setting, ds, cfg.fmdp, rep * 1000 + k)
        sequential = time.perf_counter() - t0
        t0 = time.perf_counter()
        score_all(args.setting, demos, cfg.fmdp, rep, actor_cpus=0.5, max_actors=4)
        parallel = time.perf_counter() - t0
        rows.append({"repeat": rep, "sequential_s": sequential, "parallel_s": parallel, "ratio": parallel / sequential})
        print(json.dumps(rows[-1]))
    ray.shutdown()
    ratios = [r["ratio"] for r in rows]
    print(
        f"{args.setting}: {len(demos)} f-MDPs x {args.steps} steps; parallel/sequential wall time "
        f"{min(ratios):.2f}-{max(ratios):.2f} (2 CPUs, 4 actors); options {fmdp}"
    )


if __name__ == "__main__":
    main()
