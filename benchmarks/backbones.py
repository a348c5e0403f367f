"""Stage 2's backbones side by side: wall time, environment steps per second, return at equal wall
time, and the step rate against the simulator's own.

In one process, one torch thread, the backbones take turns (their order alternates between
repeats). Each trains GAIfO on the setting's imitator with the chosen method's weights for the
same wall time (or until ``--steps``, whichever comes first), with no evaluation during training,
and is then evaluated (10 deterministic episodes, true reward). A backbone is a preset's name, or
``LABEL=JSON``: the GAIfO fields of the JSON over the setting's defaults (e.g.
``ppo-gail='{"backbone": "ppo", "reward": "gail"}'``). Beside them, in the same run, the simulator's own rate: ``mj_step`` on the
imitator's compiled model (MuJoCo settings; an env step is ``frame_skip`` of them), or
``env.step`` with random actions (the point mass). Usage:

    .venv/bin/python benchmarks/backbones.py [--setting hopper] [--seconds 600] [--steps N]
        [--backbones paper ppo sac LABEL=JSON ...] [--method oracle] [--repeats 1] [--json-out FILE]

Needs ``harness demos build SETTING`` first (MuJoCo settings).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from algos.gaifo import ExpertPairs, WeightedGaifo, _GaifoCallback
from algos.pipeline import baseline_weights, load_demonstrations
from envs import SETTINGS, get_setting
from harness import paths
from harness.config import make_trial_config
from harness.provenance import write_benchmark_result


class _Deadline(BaseCallback):
    """GAIfO's own callback, stopping training once ``seconds`` of wall time have passed."""

    def __init__(self, inner: _GaifoCallback, seconds: float) -> None:
        super().__init__()
        self.inner, self.seconds = inner, seconds

    def _init_callback(self) -> None:
        self.inner.init_callback(self.model)
        self.deadline = time.perf_counter() + self.seconds

    def _on_step(self) -> bool:
        self.inner.update_locals(self.locals)
        self.inner.on_step()
        return time.perf_counter() < self.deadline

    def _on_rollout_end(self) -> None:
        self.inner.on_rollout_end()


def simulator_rate(setting, seconds: float = 3.0) -> dict[str, float]:
    """Raw steps per second of the imitator's simulator, and what one env step costs in them."""
    env = setting.imitator.make()
    env.reset(seed=0)
    u = env.unwrapped
    if hasattr(u, "model") and hasattr(u, "data"):
        import mujoco

        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for _ in range(1000):
                mujoco.mj_step(u.model, u.data)
            n += 1000
        rate = n / (time.perf_counter() - t0)
        return {
            "mj_step_per_s": rate,
            "frame_skip": float(u.frame_skip),
            "env_step_equivalent_per_s": rate / u.frame_skip,
        }
    rng = np.random.default_rng(0)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, size=env.action_space.shape))
        n += 1
        if term or trunc:
            env.reset()
    rate = n / (time.perf_counter() - t0)
    return {"env_step_per_s": rate, "env_step_equivalent_per_s": rate}


def parse_backbone(text: str) -> tuple[str, dict]:
    """'sac' -> ('sac', {'backbone': 'sac'}); 'LABEL={...}' -> ('LABEL', {...})."""
    if "=" not in text:
        return text, {"backbone": text}
    label, fields = text.split("=", 1)
    return label, json.loads(fields)


def run_backbone(setting, demos, weights, backbone: str, seconds: float, seed: int, steps: int | None) -> dict:
    label, fields = parse_backbone(backbone)
    over = {**fields, "eval_every": 10**9, **({"steps": steps} if steps else {})}
    cfg = make_trial_config({"setting": setting.name, "gaifo": over}).gaifo
    names = list(demos)
    horizon = setting.horizon if cfg.absorbing else None
    pairs = ExpertPairs.from_demonstrations([demos[n] for n in names], [weights[n] for n in names], horizon)
    g = WeightedGaifo(setting.imitator.make, pairs, cfg, seed)
    t0 = time.perf_counter()
    g.model.learn(total_timesteps=cfg.steps, callback=_Deadline(_GaifoCallback(g, None), seconds))
    wall = time.perf_counter() - t0
    ret = g.record_eval(g.model.num_timesteps)
    return {
        "backbone": backbone,
        "seconds": wall,
        "env_steps": g.model.num_timesteps,
        "steps_per_s": g.model.num_timesteps / wall,
        "return": ret,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--setting", default="hopper", choices=list(SETTINGS))
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--steps", type=int, help="stop at this many environment steps (default: the setting's budget)")
    ap.add_argument("--backbones", nargs="+", default=["paper", "ppo", "sac"])
    ap.add_argument("--method", default="oracle", help="the weighting imitated (a method without an f-MDP)")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json-out", help="also write the rows to this file")
    args = ap.parse_args()
    torch.set_num_threads(1)
    setting = get_setting(args.setting)
    demos = load_demonstrations(setting, paths.data_dir())
    weights = baseline_weights(args.method, setting, demos, seed=args.seed)
    rows = []
    for rep in range(args.repeats):
        order = args.backbones if rep % 2 == 0 else args.backbones[::-1]
        sim = simulator_rate(setting)
        for b in order:
            row = {
                "repeat": rep,
                "setting": args.setting,
                "method": args.method,
                **run_backbone(setting, demos, weights, b, args.seconds, args.seed + rep, args.steps),
            }
            row["vs_simulator"] = row["steps_per_s"] / sim["env_step_equivalent_per_s"]
            rows.append({**row, **{f"sim_{k}": v for k, v in sim.items()}})
            print(json.dumps(rows[-1]), flush=True)
    budget = f"at most {args.seconds:.0f} s" + (f" or {args.steps:,} steps" if args.steps else "")
    print(f"\n{args.setting}, {args.method} weights, {budget} each:")
    print("| backbone | seconds | env steps | steps/s | x simulator | return |\n|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['backbone']} | {r['seconds']:.0f} | {r['env_steps']:,} | {r['steps_per_s']:.0f} "
            f"| {r['vs_simulator']:.3f} | {r['return']:.1f} |"
        )
    if args.json_out:
        write_benchmark_result(args.json_out, rows)


if __name__ == "__main__":
    main()
