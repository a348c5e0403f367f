"""Stage 2's methods side by side: wall time of each method's own stage 2 on one setting, beside
GAIfO's (the gail method's), in one process with one torch thread, the methods taking turns (their
order alternates between repeats).

A method runs its stage 2 with the setting's budget options (algos.presets), its environment
steps cut to ``--steps``: GAIfO and SAIL learn from the imitator's own environment steps, and
their wall time is reported per 1e5 of them (SAIL's pretraining included: it is part of what a
trial pays); DCC takes no RL steps, its cost is its whole run at its defaults (the random
episodes, pretraining, the action maps' epochs), reported per trial: its phases are timed over
``--dcc-epochs`` epochs each and the run's 30 + 30 epochs computed from those rates (an epoch
costs the same throughout). Every method keeps its own evaluations (10 deterministic episodes
each) inside the timed run. Usage:

    .venv/bin/python benchmarks/method_cost.py [--setting swimmer] [--methods gail sail dcc]
        [--steps 100000] [--dcc-epochs 3] [--repeats 1] [--seed 0] [--json-out FILE]

Needs ``harness demos build SETTING`` first (MuJoCo settings).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import torch

from algos.config import DccConfig
from algos.dcc import Dcc
from algos.pipeline import imitate, load_demonstrations
from algos.trial import METHODS
from envs import SETTINGS, get_setting
from harness import paths
from harness.config import make_trial_config
from harness.provenance import write_benchmark_result


def time_dcc(setting: Any, demos: dict, weights: dict, config: DccConfig, seed: int, epochs: int) -> dict:
    """DCC's phases timed at ``epochs`` epochs of pretraining and of the maps (each evaluated),
    and its whole run at ``config``'s epochs from those rates (every epoch costs the same)."""
    names = list(demos)
    short = config.model_copy(update={"pretrain_epochs": epochs, "epochs": epochs})
    t0 = time.perf_counter()
    dcc = Dcc(setting.imitator.make, [demos[n] for n in names], [weights[n] for n in names], short, seed)
    t1 = time.perf_counter()
    dcc.pretrain()
    t2 = time.perf_counter()
    dcc.record_eval(untranslated=True)
    for _ in range(epochs):
        dcc.train_epoch()
        dcc.record_eval()
    t3 = time.perf_counter()
    full = (t1 - t0) + (t2 - t1) * config.pretrain_epochs / epochs + (t3 - t2) * config.epochs / epochs
    return {
        "random_episodes_s": round(t1 - t0, 1),
        "pretrain_s_per_epoch": round((t2 - t1) / epochs, 2),
        "maps_s_per_epoch_with_eval": round((t3 - t2) / epochs, 2),
        "measured_epochs": epochs,
        "seconds": round(full, 1),
        "curve_steps": config.epochs * config.steps_per_epoch,
        "final_return": round(dcc.result.final_return, 2),
    }


def run_one(setting_name: str, method: str, steps: int, seed: int, dcc_epochs: int) -> dict:
    """One method's stage 2, timed: its wall seconds, its curve's last step and final return
    (DCC: its whole run at its defaults, from ``dcc_epochs`` epochs of each phase)."""
    raw = {"setting": setting_name, "method": method, "seed": seed}
    cfg = make_trial_config(raw)
    if cfg.imitation in ("gaifo", "sail"):
        cfg = make_trial_config({**raw, cfg.imitation: {"steps": steps}})
    setting = get_setting(setting_name)
    demos = load_demonstrations(setting, paths.data_dir())
    weights = METHODS[method].baseline(setting, demos, cfg)  # type: ignore[misc]
    if isinstance(cfg.stage2, DccConfig):
        return {"method": method, "imitation": cfg.imitation} | time_dcc(
            setting, demos, weights, cfg.stage2, seed, dcc_epochs
        )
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
    ap.add_argument("--setting", default="swimmer", choices=list(SETTINGS))
    ap.add_argument("--methods", nargs="+", default=["gail", "sail", "dcc"])
    ap.add_argument("--steps", type=int, default=100_000, help="environment steps of GAIfO and SAIL")
    ap.add_argument("--dcc-epochs", type=int, default=3, help="epochs of each DCC phase timed (its defaults: 30)")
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
            row = run_one(args.setting, m, args.steps, args.seed, args.dcc_epochs) | {"repeat": r}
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
        write_benchmark_result(args.json_out, summary)


if __name__ == "__main__":
    main()
