"""Stage 2's methods side by side: wall time of each method's own stage 2 on one setting, beside
GAIfO's (the gail method's), in one process with one torch thread, the methods taking turns (their
order alternates between repeats).

A method runs its stage 2 with the setting's budget options (algos.presets), its environment
steps cut to ``--steps``: GAIfO and SAIL learn from the imitator's own environment steps, and
their wall time is reported per 1e5 of them (SAIL's pretraining included: it is part of what a
trial pays); DCC takes no RL steps, its cost is its whole run at its defaults (the random
episodes, pretraining, the action maps' epochs), reported per trial. Every method keeps its own
evaluations (10 deterministic episodes each) inside the timed run. Usage:

    .venv/bin/python benchmarks/method_cost.py [--setting swimmer] [--methods gail sail dcc]
        [--steps 100000] [--repeats 1] [--seed 0] [--json-out FILE]

Needs ``harness demos build SETTING`` first (MuJoCo settings).
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from algos.pipeline import imitate, load_demonstrations
from algos.trial import METHODS
from envs import get_setting
from harness import paths
from harness.config import make_trial_config


def run_one(setting_name: str, method: str, steps: int, seed: int) -> dict:
    """One method's stage 2, timed: its wall seconds, its curve's last step and final return."""
    raw = {"setting": setting_name, "method": method, "seed": seed}
    cfg = make_trial_config(raw)
    if cfg.imitation in ("gaifo", "sail"):
        cfg = make_trial_config({**raw, cfg.imitation: {"steps": steps}})
    setting = get_setting(setting_name)
    demos = load_demonstrations(setting, paths.data_dir())
    weights = METHODS[method].baseline(setting, demos, cfg)  # type: ignore[misc]
    start = time.perf_counter()
    result = imitate(setting, demos, weights, cfg.stage2, seed)
    seconds = time.perf_counter() - start
    row = {
        "method": method,
        "imitation": cfg.imitation,
        "seconds": round(seconds, 1),
        "curve_steps": result.curve[-1][0],
        "final_return": round(result.final_return, 2),
    }
    if cfg.imitation in ("gaifo", "sail"):
        row["seconds_per_1e5_env_steps"] = round(seconds / result.curve[-1][0] * 1e5, 1)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--setting", default="swimmer")
    ap.add_argument("--methods", nargs="+", default=["gail", "sail", "dcc"])
    ap.add_argument("--steps", type=int, default=100_000, help="environment steps of GAIfO and SAIL")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json-out")
    args = ap.parse_args()
    for m in args.methods:
        if m not in METHODS or METHODS[m].baseline is None:
            ap.error(f"--methods: {m!r} is not a method with weights of its own (stage 1 is not timed here)")
    torch.set_num_threads(1)
    rows = []
    for r in range(args.repeats):
        order = args.methods if r % 2 == 0 else args.methods[::-1]
        for m in order:
            row = run_one(args.setting, m, args.steps, args.seed) | {"repeat": r}
            rows.append(row)
            print(json.dumps(row), flush=True)
    base = [x["seconds_per_1e5_env_steps"] for x in rows if x["imitation"] == "gaifo"]
    summary = {
        "setting": args.setting,
        "steps": args.steps,
        "rows": rows,
        "gaifo_seconds_per_1e5": sum(base) / len(base) if base else None,
    }
    if base:
        for x in rows:
            key = "seconds_per_1e5_env_steps" if "seconds_per_1e5_env_steps" in x else "seconds"
            x["against_gail_per_1e5"] = round(x[key] / summary["gaifo_seconds_per_1e5"], 2)
    print(json.dumps(summary, indent=1))
    if args.json_out:
        with open(args.json_out, "w") as f:
            json.dump(summary, f, indent=1)


if __name__ == "__main__":
    main()
