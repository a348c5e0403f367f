"""Where a goal-VAE imitator ends its episode: after every ``--every`` training iterations, one
deterministic episode of the trial's policy, with its length, whether it reached the goal, its
last position, that position's distance to the goal and how far it moved over its last 100 steps
(0: it came to rest).

    .venv/bin/python benchmarks/goal_vae_stall.py --setting panda --method oracle --seed 101 \\
        [--iterations 20] [--every 5]
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from algos.goal_vae import WeightedGoalVae
from algos.pipeline import load_demonstrations
from algos.seeds import EVAL_SEED_OFFSET
from algos.trial import trial_weights
from envs import SETTINGS, get_setting
from harness import paths
from harness.config import make_trial_config


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--setting", default="panda", choices=list(SETTINGS))
    p.add_argument("--method", default="oracle", choices=("oracle", "gail"))
    p.add_argument("--seed", type=int, default=101)
    p.add_argument("--iterations", type=int, default=20)
    p.add_argument("--every", type=int, default=5)
    args = p.parse_args()
    torch.set_num_threads(1)
    setting = get_setting(args.setting)
    cfg = make_trial_config(
        {"setting": args.setting, "method": args.method, "seed": args.seed, "imitation": "goal_vae"}
    )
    tw = trial_weights(cfg, load_demonstrations(setting, paths.data_dir()))
    names = list(tw.demos)
    vae = WeightedGoalVae(
        setting.imitator.make, [tw.demos[n] for n in names], [tw.weights[n] for n in names], cfg.goal_vae, args.seed
    )
    goal = _goal(args.setting)
    for it in range(1, args.iterations + 1):
        vae.train_iteration()
        if it % args.every:
            continue
        env = setting.imitator.make()
        obs, _ = env.reset(seed=EVAL_SEED_OFFSET + args.seed)
        path = [vae.handles.waypoint_position(obs)]
        steps, done = 0, False
        info: dict[str, object] = {}
        while not done:
            obs, _, terminated, truncated, info = env.step(vae.act(obs))
            path.append(vae.handles.waypoint_position(obs))
            steps += 1
            done = terminated or truncated
        env.close()
        end = np.asarray(path[-1])
        row = {
            "iteration": it,
            "steps": steps,
            "success": info.get("is_success"),
            "end": [round(float(x), 4) for x in end],
            "distance_to_goal": round(float(np.linalg.norm(end - goal[: len(end)])), 4),
            "moved_last_100": round(float(np.linalg.norm(end - np.asarray(path[max(0, len(path) - 101)]))), 4),
        }
        print(json.dumps(row), flush=True)


def _goal(setting: str) -> np.ndarray:
    """The goal of the scripted settings (the arm's shelf, the point mass's target)."""
    if setting == "panda":
        from envs.panda import GOAL

        return np.asarray(GOAL)
    from envs.pointmass import GOAL as POINT_GOAL

    return np.asarray(POINT_GOAL)


if __name__ == "__main__":
    main()
