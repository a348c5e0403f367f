"""Do a setting's infeasible demonstrations mislead its stage 2 at all?

Stage 2 is trained three times per seed on the same demonstrations with fixed weights: only the
demonstrators the setting labels feasible (the oracle), only the infeasible ones, and all of them
uniformly (gail). If imitating only the infeasible demonstrators reaches the same return and
success as the oracle, no weighting can matter on this setting with this stage 2, and a table of
ours against gail there says nothing about feasibility.

    .venv/bin/python benchmarks/misleading.py --setting panda --imitation goal_vae \\
        [--over '{"goal_vae": {"iterations": 20}}'] [--seeds 100 101 102] [--json-out FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algos.pipeline import imitate, load_demonstrations
from envs import SETTINGS, get_setting
from harness import paths
from harness.config import make_trial_config
from harness.provenance import write_benchmark_result

WEIGHTINGS = ("oracle", "infeasible-only", "gail")


def weights_of(kind: str, feasible: dict[str, bool], sizes: dict[str, int]) -> dict[str, np.ndarray]:
    """Per demonstrator: 1 for every demonstration the weighting keeps, 0 for the others."""
    keep = {"oracle": lambda f: f, "infeasible-only": lambda f: not f, "gail": lambda f: True}[kind]
    return {n: np.full(sizes[n], 1.0 if keep(feasible[n]) else 0.0) for n in sizes}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--setting", required=True, choices=list(SETTINGS))
    p.add_argument("--imitation", default="gaifo", choices=("gaifo", "goal_vae", "sail"))
    p.add_argument("--over", default="{}", help="trial options over the setting's (JSON)")
    p.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102])
    p.add_argument("--json-out", type=Path)
    args = p.parse_args()
    torch.set_num_threads(1)
    setting = get_setting(args.setting)
    cfg = make_trial_config({"setting": args.setting, "imitation": args.imitation, **json.loads(args.over)})
    demos = load_demonstrations(setting, paths.data_dir())
    feasible = {d.name: d.feasible for d in setting.demonstrators}
    sizes = {n: len(ds) for n, ds in demos.items()}
    rows: list[dict[str, Any]] = []
    for seed in args.seeds:
        for kind in WEIGHTINGS:
            started = time.perf_counter()
            result = imitate(setting, demos, weights_of(kind, feasible, sizes), cfg.stage2, seed)
            row = {
                "seed": seed,
                "weighting": kind,
                "final_return": result.final_return,
                "final_success": result.final_success,
                "seconds": round(time.perf_counter() - started, 1),
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
    print("\n| weighting | final return per seed | mean +- std | success rate (mean) |\n|---|---|---|---|")
    for kind in WEIGHTINGS:
        rets = [r["final_return"] for r in rows if r["weighting"] == kind]
        succ = [r["final_success"] for r in rows if r["weighting"] == kind and r["final_success"] is not None]
        cells = " / ".join(f"{x:.1f}" for x in rets)
        rate = f"{np.mean(succ):.2f}" if succ else "-"
        print(
            f"| {kind} | {cells} | {np.mean(rets):.1f} +- {np.std(rets, ddof=1) if len(rets) > 1 else 0:.1f} | {rate} |"
        )
    if args.json_out:
        body = {"setting": args.setting, "imitation": args.imitation, "over": json.loads(args.over), "rows": rows}
        write_benchmark_result(args.json_out, body)


if __name__ == "__main__":
    main()
