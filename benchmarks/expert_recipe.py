"""Expert recipes side by side: dynamics variants' experts trained from scratch under several
recipes (and seeds), in parallel processes, one torch thread each.

Each recipe is the variant's own (``harness.expert_training.recipe``) for its algorithm (PPO
unless the fields name ``"algorithm": "sac"``) with the fields given overridden:
``LABEL={"field": value, ...}`` (fields of ``algos.experts.ExpertConfig``); a bare ``LABEL``
(``committed``) is the PPO recipe as it stands. Every (recipe, seed) trains ``--steps``
environment steps in a scratch folder and is scored like a committed expert (10 deterministic
episodes in its own dynamics). Nothing under ``experts/`` changes, unless ``--adopt``: then each
variant's best trained expert replaces the committed one where it returns more
(``harness.expert_training.keep_best``, as ``harness experts train --seeds`` keeps its candidates;
the expert's ``meta.json`` records every candidate and this call's recipes in its ``history``).
``--keep DIR`` keeps every trained expert folder under DIR (a committed expert's three files).
Usage:

    .venv/bin/python benchmarks/expert_recipe.py --variants Swimmer-rot3_10 Swimmer-rot3_12 \\
        --steps 1000000 --recipes committed 'zoo={"norm_reward": false, "batch_size": 64}' \\
        --seeds 0 --json-out results/expert-recipe/swimmer.json
    .venv/bin/python benchmarks/expert_recipe.py --variants Swimmer-rot3_10 --steps 300000 \
        --recipes committed 'sac={"algorithm": "sac"}' --seeds 0
    .venv/bin/python benchmarks/expert_recipe.py --variants Swimmer-rot3_10 --steps 1000000 \
        --recipes 'sac-4envs={"algorithm": "sac", "n_envs": 4}' --seeds 0 --workers 1 --adopt
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, replace
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from harness.provenance import write_benchmark_result


def parse_recipe(text: str) -> tuple[str, dict[str, Any]]:
    """'committed' -> ('committed', {}); 'LABEL={...}' -> ('LABEL', {...})."""
    if "=" not in text:
        return text, {}
    label, fields = text.split("=", 1)
    return label, json.loads(fields)


def train_one(variant_name: str, label: str, overrides: dict[str, Any], steps: int, seed: int, scratch: str) -> dict:
    import torch

    from algos.experts import train_expert
    from envs.settings import variants
    from harness.expert_training import recipe

    torch.set_num_threads(1)
    v = variants()[variant_name]
    config = replace(recipe(v, steps, overrides.get("algorithm", "ppo")), **overrides)
    meta = train_expert(v.make, Path(scratch) / f"{variant_name}-{label}-seed{seed}", config, seed=seed, resume=False)
    return {
        "variant": variant_name,
        "recipe": label,
        "overrides": overrides,
        "config": asdict(config),
        "seed": seed,
        "steps": steps,
        "seconds": meta["train_seconds_last_call"],
        "return_mean": meta["return_mean"],
        "return_std": meta["return_std"],
    }


def adopt(rows: list[dict], scratch: Path) -> None:
    """Each variant's trained experts as candidates against its committed one (``keep_best``)."""
    from harness.expert_training import experts_dir, keep_best

    call = {
        "via": "benchmarks/expert_recipe.py --adopt",
        "algorithm": ", ".join(sorted({r["config"]["algorithm"] for r in rows})),
        "fresh": True,
        "recipes": {r["recipe"]: r["overrides"] for r in rows},
    }
    for variant in sorted({r["variant"] for r in rows}):
        folders = [scratch / f"{variant}-{r['recipe']}-seed{r['seed']}" for r in rows if r["variant"] == variant]
        kept = keep_best(experts_dir() / variant, folders, call)
        print(f"{variant}: kept {kept['kept']} ({kept['return_mean']:.1f})", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", required=True, help="dynamics variants, e.g. Swimmer-rot3_10")
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--recipes", nargs="+", default=["committed"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json-out", help="also write the rows to this file")
    ap.add_argument("--keep", help="copy each trained expert's folder under this folder")
    ap.add_argument(
        "--adopt",
        action="store_true",
        help="replace each variant's committed expert by its best trained one where that returns more",
    )
    args = ap.parse_args()
    recipes = [parse_recipe(r) for r in args.recipes]
    rows = []
    if args.adopt:
        from harness.expert_training import experts_dir

        unknown = [v for v in args.variants if not (experts_dir() / v).is_dir()]
        if unknown:
            ap.error(f"--adopt: no committed expert to compare with: {', '.join(unknown)}")
        candidates = experts_dir() / ".candidates"
        candidates.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="expert-recipe-", dir=candidates if args.adopt else None) as scratch:
        with ProcessPoolExecutor(max_workers=args.workers, mp_context=get_context("spawn")) as pool:
            jobs = [
                pool.submit(train_one, variant, label, fields, args.steps, seed, scratch)
                for variant in args.variants
                for label, fields in recipes
                for seed in args.seeds
            ]
            for job in as_completed(jobs):
                row = job.result()
                rows.append(row)
                if args.keep:
                    name = f"{row['variant']}-{row['recipe']}-seed{row['seed']}"
                    shutil.copytree(Path(scratch) / name, Path(args.keep) / name, dirs_exist_ok=True)
                print(
                    f"{row['variant']} {row['recipe']} seed {row['seed']}: {row['return_mean']:.1f} +- {row['return_std']:.1f}"
                    f" ({row['seconds']:.0f} s)",
                    flush=True,
                )
        if args.adopt:
            adopt(rows, Path(scratch))
    rows.sort(key=lambda r: (r["variant"], r["recipe"], r["seed"]))
    print("\n| variant | recipe | seed | steps | seconds | expected return |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['variant']} | {r['recipe']} | {r['seed']} | {r['steps']:,} | {r['seconds']:.0f} | {r['return_mean']:.1f} +- {r['return_std']:.1f} |"
        )
    if args.json_out:
        write_benchmark_result(args.json_out, rows)


if __name__ == "__main__":
    main()
