"""Evaluation episodes: SB3's deterministic ``predict`` against ``algos.rl.deterministic_act``.

Stage 2 evaluates its generator every ``eval_every`` iterations on ``eval_episodes``
deterministic episodes, one observation at a time (with 10 episodes every 25k steps, 40% more
environment steps than the training itself on Swimmer). Both ways of acting run here side by side on
the setting's imitator, the same policy (the setting's GAIfO generator, its weights perturbed so
that it moves), the same episode seeds, alternating within each repeat, one torch thread; the
returns must be equal to the last bit. Usage:

    .venv/bin/python benchmarks/eval_throughput.py [--setting swimmer] [--backbone NAME]
        [--episodes 10] [--repeats 3] [--json-out FILE]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.env_util import make_vec_env

from algos.demonstrations import episode_outcomes
from algos.rl import deterministic_act, make_algorithm
from envs import SETTINGS, get_setting
from harness.config import make_trial_config
from harness.provenance import write_benchmark_result


def timed(env: Any, act: Any, episodes: int) -> tuple[list[float], int, float]:
    """The episodes' returns, their steps and the seconds they took."""
    steps = 0

    def counting(obs: np.ndarray) -> np.ndarray:
        nonlocal steps
        steps += 1
        return act(obs)

    start = time.perf_counter()
    outcomes = episode_outcomes(env, counting, episodes, seed=0)
    return [r for r, _ in outcomes], steps, time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--setting", default="swimmer", choices=list(SETTINGS))
    ap.add_argument("--backbone", help="a stage-2 backbone preset (default: the setting's)")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json-out")
    args = ap.parse_args()
    torch.set_num_threads(1)
    setting = get_setting(args.setting)
    spec: dict[str, Any] = {"setting": args.setting, "method": "gail"}
    if args.backbone:
        spec["gaifo"] = {"backbone": args.backbone}
    cfg = make_trial_config(spec).gaifo
    model = make_algorithm(cfg.generator, make_vec_env(setting.imitator.make, n_envs=1), cfg, seed=0)
    torch.manual_seed(0)
    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(torch.randn_like(p) * 0.3)
    ways = {
        "predict": lambda obs: model.predict(obs, deterministic=True)[0],
        "deterministic_act": deterministic_act(model.policy),
    }
    env = setting.imitator.make()
    rows: list[dict[str, Any]] = []
    for repeat in range(args.repeats):
        order = list(ways) if repeat % 2 == 0 else list(reversed(ways))
        got = {}
        for name in order:
            returns, steps, seconds = timed(env, ways[name], args.episodes)
            got[name] = returns
            rows.append({"repeat": repeat, "way": name, "steps": steps, "seconds": seconds, "rate": steps / seconds})
        assert got["predict"] == got["deterministic_act"], "the two ways acted differently"
    print(
        f"| repeat | way | steps | seconds | steps/s |  ({args.setting}, {cfg.generator}, {args.episodes} episodes,"
        f" hidden {cfg.hidden})"
    )
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['repeat']} | {r['way']} | {r['steps']:,} | {r['seconds']:.2f} | {r['rate']:,.0f} |")
    for repeat in range(args.repeats):
        rate = {r["way"]: r["rate"] for r in rows if r["repeat"] == repeat}
        print(f"repeat {repeat}: deterministic_act / predict = {rate['deterministic_act'] / rate['predict']:.2f}x")
    print("returns equal to the last bit in every repeat")
    if args.json_out:
        write_benchmark_result(
            args.json_out,
            {"setting": args.setting, "generator": cfg.generator, "episodes": args.episodes, "rows": rows},
        )


if __name__ == "__main__":
    main()
