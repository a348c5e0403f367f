"""ID-Feas's weights against how much of each demonstration it replays (``id_feas.horizon``) and
against its inverse model's network (``id_feas.network``).

For each setting, seed and horizon, the id_feas weights exactly as a trial of ``method: id_feas``
computes them (its exploration, inverse model and reference trajectories from the trial seed),
and per demonstrator the mean weight and mean tracking error, beside the reference trajectories'
error range; then the share of p_w on the demonstrators the setting labels feasible (the labels
enter only this column, never the weights). A horizon under which every weight is 0 leaves a
trial nothing to imitate. Usage:

    .venv/bin/python benchmarks/id_feas_horizon.py [--settings hopper ...] [--seeds 0 1 2 3 4]
        [--horizons full reference] [--networks residual authors] [--draw K] [--json-out FILE]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import torch

from algos.baselines import id_feas_weights
from algos.config import IdFeasConfig
from algos.pipeline import load_demonstrations
from envs import SETTINGS, get_setting
from harness import paths
from harness.provenance import write_benchmark_result


def _horizon(text: str) -> int | str:
    return text if text in ("full", "reference") else int(text)


def measure(
    setting_name: str,
    demos: dict[str, Any],
    seed: int,
    horizon: int | str,
    draw: int,
    network: str = IdFeasConfig().network,
) -> dict[str, Any]:
    setting = get_setting(setting_name)
    config = IdFeasConfig(horizon=horizon, network=network)
    start = time.perf_counter()
    weights, diagnostics = id_feas_weights(setting.imitator.make, demos, config, seed)
    seconds = time.perf_counter() - start
    lengths = {n: np.array([len(t) for t in ds.trajectories]) for n, ds in demos.items()}
    mass = {n: float(np.dot(weights[n], lengths[n])) for n in demos}
    total = sum(mass.values())
    feasible = [n for n in demos if setting.demonstrator(n).feasible]
    return {
        "setting": setting_name,
        "seed": seed,
        "horizon": horizon,
        "network": network,
        "draw": draw,
        "seconds": round(seconds, 1),
        "mean_weight": {n: float(np.mean(w)) for n, w in weights.items()},
        "feasible_share": None if total <= 0 else sum(mass[n] for n in feasible) / total,
        **diagnostics,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--settings", nargs="+", default=["hopper"], choices=list(SETTINGS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    ap.add_argument("--horizons", nargs="+", type=_horizon, default=["full", "reference"])
    ap.add_argument("--networks", nargs="+", default=[IdFeasConfig().network], choices=["residual", "authors", "mlp"])
    ap.add_argument("--draw", type=int, default=0)
    ap.add_argument("--json-out", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = []
    print(
        "| setting | seed | horizon | network | mean weight per demonstrator | share of p_w on the feasible | "
        "reference error min-max | seconds |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for setting in args.settings:
        demos = load_demonstrations(get_setting(setting), paths.data_dir(), draw=args.draw)
        digests = {n: ds.content_hash() for n, ds in demos.items()}  # once per setting, not per row
        for seed in args.seeds:
            for horizon, network in ((h, n) for h in args.horizons for n in args.networks):
                r = measure(setting, demos, seed, horizon, args.draw, network)
                r["demonstrations"] = digests
                rows.append(r)
                w = ", ".join(f"{n} {v:.2f}" for n, v in r["mean_weight"].items())
                share = "nothing to imitate" if r["feasible_share"] is None else f"{r['feasible_share']:.3f}"
                ref = (
                    f"{r.get('reference_error_min', float('nan')):.3f}-{r.get('reference_error_max', float('nan')):.3f}"
                )
                print(
                    f"| {setting} | {seed} | {horizon} | {network} | {w} | {share} | {ref} | {r['seconds']} |",
                    flush=True,
                )
    if args.json_out:
        write_benchmark_result(args.json_out, rows)


if __name__ == "__main__":
    main()
