"""How p_w's share on the feasible demonstrators (i and ii) depends on sigma, for every setting.

Reads the f-MDP scores the cache already holds (``harness feasibility``, the ranking benchmark and
the sweeps fill it) and trains nothing: a (setting, method, seed) whose four f-MDPs are not all in
the cache is reported as missing; where none is there, the script stops with an error (exit 2) and
writes nothing. For each, the share of p_w (each demonstration's weight copied
onto its pairs, normalised) on i and ii under fixed sigmas and both adaptive rules. Usage:

    .venv/bin/python benchmarks/sigma_sensitivity.py [--settings pointmass hopper ...]
        [--methods ours-paper ours-tuned] [--seeds 0 1 2] [--sigmas 0.5 1 2 5 10] [--draw K] [--json-out FILE]

The labels enter only the reported share, never the weights.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from algos.config import WeightConfig
from algos.demonstrations import DemonstrationError
from algos.fmdp import excursions
from algos.pipeline import demonstrator_weights, load_demonstrations
from algos.seeds import fmdp_seed
from algos.trial import METHODS
from envs import SETTINGS, get_setting
from harness import paths
from harness.cache import FmdpCache, fmdp_key, key_inputs
from harness.config import make_trial_config
from harness.provenance import content_digests, write_benchmark_result

STAGE1_METHODS = [m.name for m in METHODS.values() if m.uses_fmdp]
"""The methods whose weights come from stage 1's f-MDPs."""


def feasible_share(weights: dict[str, np.ndarray], demos: dict[str, Any], feasible: set[str]) -> float:
    mass = {n: float(np.dot(weights[n], [len(t) for t in demos[n].trajectories])) for n in demos}
    return sum(mass[n] for n in feasible) / sum(mass.values())


def shares(
    setting_name: str, method: str, seed: int, sigmas: list[Any], cache: FmdpCache, draw: int = 0
) -> dict[str, Any] | None:
    """p_w's share on i and ii per sigma, or None when the cache lacks one of the f-MDPs."""
    setting = get_setting(setting_name)
    cfg = make_trial_config({"setting": setting_name, "method": method, "seed": seed})
    demos = load_demonstrations(setting, paths.data_dir(), draw=draw)
    distances = {}
    for k, (name, ds) in enumerate(demos.items()):
        found = cache.get(fmdp_key(key_inputs(setting, name, ds, cfg.fmdp, fmdp_seed(seed, k))))
        if found is None:
            return None
        distances[name] = found.distances
    exc = None
    if cfg.weights.distance == "relative":
        exc = {n: excursions(setting.imitator.make, demos[n], cfg.fmdp) for n in demos}
    feasible = {d.name for d in setting.demonstrators if d.feasible}
    out = {}
    for sigma in sigmas:
        w = demonstrator_weights(distances, WeightConfig(sigma=sigma, distance=cfg.weights.distance), exc)
        out[str(sigma)] = feasible_share(w, demos, feasible)
    return {
        "setting": setting_name,
        "method": method,
        "seed": seed,
        "draw": draw,
        "distance": cfg.weights.distance,
        "demonstrations_sha256": content_digests(demos),
        "share": out,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS), metavar="SETTING")
    ap.add_argument("--methods", nargs="+", default=["ours-paper", "ours-tuned"], choices=STAGE1_METHODS)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--sigmas", nargs="+", type=float, default=[0.5, 1.0, 2.0, 5.0, 10.0])
    ap.add_argument("--draw", type=int, default=0, help="the demonstrations' draw (harness demos build --draw)")
    ap.add_argument("--json-out")
    args = ap.parse_args()
    sigmas: list[Any] = [*args.sigmas, "adaptive", "adaptive-index"]
    cache = FmdpCache(paths.fmdp_cache_dir())
    rows, missing = [], []
    for s in args.settings:
        for m in args.methods:
            for seed in args.seeds:
                try:
                    r = shares(s, m, seed, sigmas, cache, args.draw)
                except DemonstrationError:
                    missing.append(
                        f"{s} {m} seed {seed} (demonstrations not built: harness demos build {s} --draw {args.draw})"
                    )
                    continue
                if r is None:
                    missing.append(f"{s} {m} seed {seed} (not in the f-MDP cache)")
                else:
                    rows.append(r)
    if not rows:  # nothing to tabulate: no file is written
        draw = f" --draw {args.draw}" if args.draw else ""
        print(
            f"sigma_sensitivity.py: error: none of the {len(missing)} (setting, method, seed) asked for has its "
            "demonstrations built and its f-MDPs in the cache (fill it with `benchmarks/feasibility_ranking.py "
            f"--settings SETTING --method METHOD --seeds ...{draw}` or `harness feasibility`)",
            file=sys.stderr,
        )
        sys.exit(2)
    head = " | ".join(f"sigma {x}" for x in sigmas)
    print(f"| setting | method | seed | {head} |")
    print("|---|---|---|" + "---|" * len(sigmas))
    for r in rows:
        print(
            f"| {r['setting']} | {r['method']} | {r['seed']} | "
            + " | ".join(f"{r['share'][str(x)]:.2f}" for x in sigmas)
            + " |"
        )
    if missing:
        print("\nMissing: " + "; ".join(missing))
    if args.json_out:
        write_benchmark_result(args.json_out, {"rows": rows, "missing": missing})


if __name__ == "__main__":
    main()
