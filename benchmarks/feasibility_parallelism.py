"""Stage 1 wall time: 4 demonstrators' f-MDPs in parallel Ray actors vs one after another.

The parallel side is Stage 1 as ``harness feasibility`` runs it on the local 2-CPU Ray: an actor
of one CPU per demonstrator, as many at once as there are CPUs (here 2, each taking the next
demonstrator when it is done). Both runs happen in this one process, side by side, on the same
demonstrations and options, so the ratio is meaningful on a shared, noisy machine; their order
alternates from one repeat to the next. Usage:

    .venv/bin/python benchmarks/feasibility_parallelism.py [--setting hopper] [--steps 100000]
        [--repeats 2] [--also-actors 4] [--set FIELD=VALUE ...] [--json-out FILE]

MuJoCo settings need ``harness demos build SETTING`` first. No cache is used: both runs train.

``--plain DEMONSTRATOR`` measures instead how the machine itself scales, without Ray: 1, 2 and 4
plain processes at once each train that demonstrator's f-MDP (after a short warm-up call, so
imports and env building are left out) and print their training times.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import tempfile
import time
from pathlib import Path
from typing import Any

import ray
import torch
import yaml

from algos.pipeline import load_demonstrations, score_demonstrator
from envs import SETTINGS, get_setting
from harness import paths
from harness.config import make_trial_config
from harness.localray import init_local
from harness.provenance import write_benchmark_result
from harness.stage1 import score_all


def _plain_training(job: tuple[str, str, dict, int]) -> float:
    """One plain process: warm up, then the seconds one f-MDP takes to train and score."""
    setting_name, demonstrator, fmdp, seed = job
    torch.set_num_threads(1)
    cfg = make_trial_config({"setting": setting_name, "fmdp": fmdp})
    setting = get_setting(setting_name)
    ds = load_demonstrations(setting, paths.data_dir())[demonstrator]
    score_demonstrator(setting, ds, cfg.fmdp.model_copy(update={"steps": 4000}), seed + 7)
    t0 = time.perf_counter()
    score_demonstrator(setting, ds, cfg.fmdp, seed)
    return time.perf_counter() - t0


def plain_scaling(setting_name: str, demonstrator: str, fmdp: dict) -> None:
    for n in (1, 2, 4):
        with multiprocessing.get_context("spawn").Pool(n) as pool:
            times = pool.map(_plain_training, [(setting_name, demonstrator, fmdp, k) for k in range(n)])
        print(json.dumps({"processes": n, "training_s": times}))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--setting", default="pointmass", choices=list(SETTINGS))
    ap.add_argument("--steps", type=int, default=30_000)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument(
        "--also-actors",
        type=int,
        nargs="*",
        default=[],
        metavar="N",
        help="also time N actors of 2/N CPUs each (e.g. 4: one per demonstrator, time-sharing the 2 CPUs)",
    )
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", help="other f-MDP options (YAML values)")
    ap.add_argument("--plain", metavar="DEMONSTRATOR", help="time 1, 2, 4 plain processes (no Ray) instead")
    ap.add_argument("--json-out", help="also write the repeats and the pooled ratios to this file")
    args = ap.parse_args()
    torch.set_num_threads(1)
    fmdp = {"steps": args.steps}
    for item in args.set:
        field, _, value = item.partition("=")
        fmdp[field] = yaml.safe_load(value)
    if args.plain:
        plain_scaling(args.setting, args.plain, fmdp)
        return
    cfg = make_trial_config({"setting": args.setting, "fmdp": fmdp})
    setting = get_setting(args.setting)
    if all("route" in d.expert for d in setting.demonstrators):
        with tempfile.TemporaryDirectory() as tmp:
            demos = load_demonstrations(setting, Path(tmp))
    else:
        demos = load_demonstrations(setting, paths.data_dir())
    init_local(2, log_to_driver=False)

    def run_sequential(rep: int) -> tuple[float, dict[str, float]]:
        """The total seconds, and each demonstrator's."""
        each = {}
        for k, (name, ds) in enumerate(demos.items()):
            t = time.perf_counter()
            score_demonstrator(setting, ds, cfg.fmdp, rep * 1000 + k)
            each[name] = time.perf_counter() - t
        return sum(each.values()), each

    def run_parallel(rep: int, actors: int | None = None) -> float:
        t0 = time.perf_counter()
        if actors is None:  # the default: a CPU per actor, as many actors as the cluster's CPUs hold
            score_all(args.setting, demos, cfg.fmdp, rep)
        else:
            score_all(args.setting, demos, cfg.fmdp, rep, actor_cpus=2 / actors, max_actors=actors)
        return time.perf_counter() - t0

    rows: list[dict[str, Any]] = []
    for rep in range(args.repeats):
        # the order alternates, so neither side always runs on a machine the other just warmed
        if rep % 2 == 0:
            (sequential, each), parallel = run_sequential(rep), run_parallel(rep)
        else:
            parallel, (sequential, each) = run_parallel(rep), run_sequential(rep)
        rows.append(
            {
                "repeat": rep,
                "first": "sequential" if rep % 2 == 0 else "parallel",
                "sequential_s": sequential,
                "parallel_s": parallel,
                "ratio": parallel / sequential,
                "sequential_each_s": {n: round(t, 1) for n, t in each.items()},
            }
        )
        for n in args.also_actors:
            rows[-1][f"parallel_{n}_actors_s"] = t = run_parallel(rep, n)
            rows[-1][f"ratio_{n}_actors"] = t / sequential
        print(json.dumps(rows[-1]))
    ray.shutdown()
    ratios = [r["ratio"] for r in rows]
    # pooled over the repeats: the machine's slow drift in speed cancels better than in one repeat
    pooled = sum(r["parallel_s"] for r in rows) / sum(r["sequential_s"] for r in rows)
    print(
        f"{args.setting}: {len(demos)} f-MDPs x {args.steps} steps; parallel/sequential wall time "
        f"{min(ratios):.2f}-{max(ratios):.2f}, pooled {pooled:.2f} (2 CPUs, an actor of 1 CPU each); "
        f"options {fmdp}"
    )
    pooled_also = {}
    for n in args.also_actors:
        pooled_also[n] = sum(r[f"parallel_{n}_actors_s"] for r in rows) / sum(r["sequential_s"] for r in rows)
        print(f"  {n} actors of {2 / n:g} CPU: pooled {pooled_also[n]:.2f}")
    if args.json_out:
        write_benchmark_result(
            args.json_out,
            {
                "setting": args.setting,
                "fmdp": fmdp,
                "demonstrators": list(demos),
                "pooled_ratio": pooled,
                "pooled_ratio_also_actors": pooled_also,
                "rows": rows,
            },
        )


if __name__ == "__main__":
    main()
