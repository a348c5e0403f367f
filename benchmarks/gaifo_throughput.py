"""GAIfO training throughput vs the same SB3 algorithm on the true reward, side by side.

Same imitator env, same RL options (the setting's GAIfO defaults unless overridden), one torch
thread, runs alternating in this one process. GAIfO's periodic evaluation episodes are switched off
for the ratio (they are not training steps); the discriminator's reward, the pair recording and
the discriminator updates are all counted. ``--mode-switch`` adds a third run to each repeat: GAIfO
whose reward switches the discriminator to eval mode and back at every vector step even though
its layers compute the same in both (what ``Discriminator.reward`` skips unless dropout or spectral
norm make the modes differ). Usage:

    .venv/bin/python benchmarks/gaifo_throughput.py [--setting hopper] [--steps 50000] [--repeats 3]
        [--mode-switch] [--json-out FILE]

Needs ``harness demos build SETTING`` first (the expert pairs).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from algos.gaifo import ExpertPairs, WeightedGaifo
from algos.pipeline import load_demonstrations
from algos.rl import make_algorithm
from envs import SETTINGS, get_setting
from harness import paths
from harness.config import make_trial_config
from harness.provenance import write_benchmark_result


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--setting", default="hopper", choices=list(SETTINGS))
    ap.add_argument("--steps", type=int, default=50_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--generator", choices=["trpo", "ppo"])
    ap.add_argument("--mode-switch", action="store_true", help="also time GAIfO switching modes at every step")
    ap.add_argument("--json-out", help="also write the repeats to this file")
    args = ap.parse_args()
    torch.set_num_threads(1)
    setting = get_setting(args.setting)
    over = {"steps": args.steps, "eval_every": 10**9}
    if args.generator:
        over["generator"] = args.generator
    cfg = make_trial_config({"setting": args.setting, "gaifo": over}).gaifo
    demos = load_demonstrations(setting, paths.data_dir())
    pairs = ExpertPairs.from_demonstrations(list(demos.values()), [np.ones(len(d)) for d in demos.values()])
    rows = []
    for rep in range(args.repeats):
        venv = DummyVecEnv([setting.imitator.make for _ in range(cfg.n_envs)])
        venv.seed(rep)
        plain = make_algorithm(cfg.generator, venv, cfg, seed=rep)
        t0 = time.perf_counter()
        plain.learn(total_timesteps=cfg.steps)
        sb3 = plain.num_timesteps / (time.perf_counter() - t0)
        gaifo = WeightedGaifo(setting.imitator.make, pairs, cfg, seed=rep)
        t0 = time.perf_counter()
        gaifo.model.learn(total_timesteps=cfg.steps, callback=_callback(gaifo))
        ours = gaifo.model.num_timesteps / (time.perf_counter() - t0)
        rows.append({"repeat": rep, "sb3_steps_per_s": sb3, "gaifo_steps_per_s": ours, "ratio": ours / sb3})
        if args.mode_switch:
            switching = WeightedGaifo(setting.imitator.make, pairs, cfg, seed=rep)
            switching.discriminator.mode_dependent = True
            t0 = time.perf_counter()
            switching.model.learn(total_timesteps=cfg.steps, callback=_callback(switching))
            rate = switching.model.num_timesteps / (time.perf_counter() - t0)
            rows[-1].update({"mode_switch_steps_per_s": rate, "mode_switch_ratio": rate / sb3})
        print(json.dumps(rows[-1]), flush=True)
    ratios = [r["ratio"] for r in rows]
    print(
        f"{args.setting}, {cfg.generator}, batch {cfg.batch_steps}, {cfg.n_envs} envs, {cfg.steps} steps: "
        f"SB3 {np.median([r['sb3_steps_per_s'] for r in rows]):.0f} steps/s, GAIfO "
        f"{np.median([r['gaifo_steps_per_s'] for r in rows]):.0f} steps/s, ratio {min(ratios):.2f}-{max(ratios):.2f}"
    )
    if args.mode_switch:
        switched = [r["mode_switch_ratio"] for r in rows]
        print(f"GAIfO switching modes at every step: ratio {min(switched):.2f}-{max(switched):.2f}")
    if args.json_out:
        write_benchmark_result(
            args.json_out,
            {
                "setting": args.setting,
                "generator": cfg.generator,
                "batch_steps": cfg.batch_steps,
                "n_envs": cfg.n_envs,
                "steps": cfg.steps,
                "mode_switch": args.mode_switch,
                "rows": rows,
            },
        )


def _callback(trainer: WeightedGaifo):
    from algos.gaifo import _GaifoCallback

    return _GaifoCallback(trainer, None)


if __name__ == "__main__":
    main()
