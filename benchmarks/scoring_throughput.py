"""Scoring throughput: simulator steps per second of f-MDP scoring vs the raw env step rate.

In one process, alternating, on one core: (a) the raw rate, ``env.step`` of the imitator with
pre-drawn random actions (resetting when an episode ends); (b) scoring every demonstration of one
demonstrator with an f-MDP policy of the configured architecture, for several ``score_batch``
sizes. Scoring cost does not depend on how trained the policy is, so the policy is freshly built.
Usage:

    .venv/bin/python benchmarks/scoring_throughput.py [--setting hopper] [--demonstrator gravity2]
        [--batches 1 16 64 256] [--repeats 3] [--count 200] [--json-out FILE]

Needs ``harness demos build SETTING`` first.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from algos.fmdp import FeasibilityMDP, score_demonstrations
from algos.pipeline import load_demonstrations
from algos.rl import make_algorithm
from envs import SETTINGS, get_setting
from harness import paths
from harness.config import make_trial_config
from harness.provenance import write_benchmark_result


def raw_rate(make_env, steps: int, seed: int) -> float:
    env = make_env()
    env.reset(seed=seed)
    actions = (
        np.random.default_rng(seed)
        .uniform(env.action_space.low, env.action_space.high, size=(steps, *env.action_space.shape))
        .astype(env.action_space.dtype)
    )
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--setting", default="hopper", choices=list(SETTINGS))
    ap.add_argument("--demonstrator", default="gravity2")
    ap.add_argument("--batches", nargs="+", type=int, default=[1, 16, 64, 256])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--count", type=int, default=200, help="demonstrations scored (the first this many)")
    ap.add_argument("--raw-steps", type=int, default=20_000)
    ap.add_argument("--json-out", help="also write the repeats to this file")
    args = ap.parse_args()
    torch.set_num_threads(1)
    setting = get_setting(args.setting)
    cfg = make_trial_config({"setting": args.setting}).fmdp
    ds = load_demonstrations(setting, paths.data_dir())[args.demonstrator]
    ds = ds.subset(min(1.0, args.count / len(ds)), seed=0)
    venv = DummyVecEnv([lambda: FeasibilityMDP(setting.imitator.make, ds, cfg)])
    policy = make_algorithm(cfg.rl, venv, cfg, seed=0)
    rows = []
    for rep in range(args.repeats):
        raw = raw_rate(setting.imitator.make, args.raw_steps, rep)
        row = {"repeat": rep, "raw_steps_per_s": raw}
        for b in args.batches:
            c = cfg.model_copy(update={"score_batch": b})
            t0 = time.perf_counter()
            scores = score_demonstrations(policy, setting.imitator.make, ds, c, seed=rep)
            rate = scores.sim_steps / (time.perf_counter() - t0)
            row[f"score_batch_{b}_steps_per_s"] = rate
            row[f"score_batch_{b}_ratio"] = rate / raw
        rows.append(row)
        print(json.dumps(row), flush=True)
    print(
        f"{args.setting}/{args.demonstrator}: {len(ds)} demonstrations x horizon {cfg.horizon_steps(1000)}; "
        f"raw env.step {np.median([r['raw_steps_per_s'] for r in rows]):.0f} steps/s"
    )
    for b in args.batches:
        ratios = [r[f"score_batch_{b}_ratio"] for r in rows]
        rates = [r[f"score_batch_{b}_steps_per_s"] for r in rows]
        print(f"  score_batch {b:>4}: {np.median(rates):8.0f} steps/s, {min(ratios):.2f}-{max(ratios):.2f} x raw")
    if args.json_out:
        write_benchmark_result(
            args.json_out,
            {
                "setting": args.setting,
                "demonstrator": args.demonstrator,
                "demonstrations": len(ds),
                "horizon": cfg.horizon_steps(1000),
                "rows": rows,
            },
        )


if __name__ == "__main__":
    main()
