"""The scale plan (docs/GUIDE.md), computed from the sweep specs and measured throughput.

    .venv/bin/python benchmarks/scale_plan.py [--gaifo-rate 1100] [--fmdp-rate 2400] [--cpus 64] [--dcc-hours 0.45]
        [--goal-vae-hours 0.092]

For each spec under sweeps/ (at its full scale): trials, GAIfO CPU-hours (trial budgets / the
GAIfO rate per CPU), distinct f-MDPs (one per setting, demonstrator, seed, demonstration subset
and f-MDP options: what the cache trains) and their CPU-hours, and the wall time on --cpus CPUs with one CPU per trial
(trials run in waves; a trial is one process, so its own length bounds the wall time). Rates are
environment steps per second per CPU, measured (docs/GUIDE.md, BENCHMARKS.md).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from algos.trial import METHODS
from envs import get_setting
from harness.config import TrialConfig, load_sweep_spec

ROOT = Path(__file__).resolve().parents[1]


def stage2_hours(t: TrialConfig, gaifo_rate: float, dcc_hours: float, goal_vae_hours: float) -> float:
    """CPU-hours of one trial's stage 2: its environment steps at GAIfO's rate (SAIL's too: its
    own rate is not measured); DCC and the goal VAE take no RL steps, so their measured hours (at
    DCC's default 60 epochs, at 20 goal-VAE iterations) scaled by their epochs or iterations."""
    if t.imitation == "dcc":
        return dcc_hours * (t.dcc.pretrain_epochs + t.dcc.epochs) / 60
    if t.imitation == "goal_vae":
        return goal_vae_hours * t.goal_vae.iterations / 20
    return (t.sail.steps if t.imitation == "sail" else t.gaifo.steps) / gaifo_rate / 3600


def plan(
    path: Path, gaifo_rate: float, fmdp_rate: float, cpus: int, dcc_hours: float = 0.45, goal_vae_hours: float = 0.092
) -> dict:
    spec = load_sweep_spec(path)
    trials = spec.trials() if spec.search is None else spec.trials()[:1] * spec.search.num_samples
    gaifo_h = [stage2_hours(t, gaifo_rate, dcc_hours, goal_vae_hours) for t in trials]
    fmdps: dict[str, int] = {}
    for t in trials:
        if METHODS[t.method].uses_fmdp:
            # an f-MDP per subset unless it trains on the full sets (fmdp.train_on 'all')
            subset = t.demo_percentage if t.fmdp.train_on == "subset" else 100.0
            key = [t.setting, t.seed, subset, t.fmdp.model_dump(mode="json")]
            steps = t.fmdp.steps * len(get_setting(t.setting).demonstrators)
            if t.acquisition is None:
                fmdps[json.dumps(key, sort_keys=True)] = steps
            else:  # D.2: f-MDPs on the initial sets (shared by budgets and modes), then on the acquired ones
                fmdps[json.dumps(key + [t.acquisition.initial], sort_keys=True)] = steps
                fmdps[json.dumps(key + [t.acquisition.model_dump(mode="json")], sort_keys=True)] = steps
    waves = math.ceil(len(trials) / cpus)
    return {
        "spec": path.stem,
        "trials": len(trials),
        "gaifo_cpu_h": sum(gaifo_h),
        "fmdps": sum(len(get_setting(json.loads(k)[0]).demonstrators) for k in fmdps),
        "fmdp_cpu_h": sum(fmdps.values()) / fmdp_rate / 3600,
        "wall_h": waves * max(gaifo_h),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gaifo-rate", type=float, default=1100.0)
    ap.add_argument("--fmdp-rate", type=float, default=2400.0)
    ap.add_argument("--cpus", type=int, default=64)
    ap.add_argument(
        "--dcc-hours", type=float, default=0.45, help="CPU-hours of a DCC trial at its defaults (Swimmer, measured)"
    )
    ap.add_argument(
        "--goal-vae-hours",
        type=float,
        default=0.092,
        help="CPU-hours of a goal-VAE trial of 20 iterations (the robot arm's two-core profile, measured)",
    )
    args = ap.parse_args()
    print("| spec | trials | GAIfO CPU-h | f-MDPs trained | f-MDP CPU-h | wall on", args.cpus, "CPUs |")
    print("|---|---|---|---|---|---|")
    total = 0.0
    for path in sorted((ROOT / "sweeps").glob("*.yaml")):
        p = plan(path, args.gaifo_rate, args.fmdp_rate, args.cpus, args.dcc_hours, args.goal_vae_hours)
        total += p["gaifo_cpu_h"] + p["fmdp_cpu_h"]
        print(
            f"| {p['spec']} | {p['trials']} | {p['gaifo_cpu_h']:,.1f} | {p['fmdps']} | "
            f"{p['fmdp_cpu_h']:,.1f} | {p['wall_h']:,.1f} h |"
        )
    print(f"\nAll specs: {total:,.0f} CPU-hours")


if __name__ == "__main__":
    main()
