"""Training the MuJoCo experts on Ray (one task per dynamics variant, both cores busy).

Experts live in ``experts/<variant>/`` (committed: a small policy, its observation statistics and
``meta.json`` with budget and returns). Training again continues from the committed expert, so a
budget can be raised in steps; ``--fresh`` starts over.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import ray

from algos.experts import ExpertConfig, train_expert
from envs import SETTINGS, Variant, get_setting
from envs.settings import variants
from harness import paths

RECIPE_BY_ENV: dict[str, dict[str, Any]] = {
    "Swimmer": {"gamma": 0.9999},  # its forward reward needs a long horizon (as in rl-zoo)
}


def experts_dir() -> Path:
    return paths.ROOT / "experts"


def variants_of(setting_names: list[str] | None) -> list[Variant]:
    """The distinct MuJoCo variants of these settings (all settings when None)."""
    if setting_names is None:
        return [v for v in variants().values() if not v.name.startswith("PointMass")]
    out: dict[str, Variant] = {}
    for name in setting_names:
        s = get_setting(name)
        if s.env == "PointMass":
            continue
        for v in (s.imitator, *(d.variant for d in s.demonstrators)):
            out.setdefault(v.name, v)
    return list(out.values())


def recipe(variant: Variant, steps: int) -> ExpertConfig:
    return ExpertConfig(steps=steps, **RECIPE_BY_ENV.get(variant.name.split("-")[0], {}))


@ray.remote(num_cpus=1)
def _train(variant_name: str, folder: str, steps: int, seed: int, resume: bool) -> dict[str, Any]:
    import torch

    torch.set_num_threads(1)
    v = variants()[variant_name]
    meta = train_expert(v.make, Path(folder), recipe(v, steps), seed=seed, resume=resume)
    return {"variant": variant_name, **meta}


def train_all(
    vs: list[Variant], steps: int, seed: int = 0, resume: bool = True, on_done: Any = None
) -> list[dict[str, Any]]:
    refs = [_train.remote(v.name, str(experts_dir() / v.name), steps, seed, resume) for v in vs]
    results = []
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        results.append(ray.get(done[0]))
        if on_done:
            on_done(results[-1])
    return results


def table(vs: list[Variant]) -> str:
    """Markdown: each expert's role, budget and expected return beside the paper's Table 4."""
    import json

    rows = [
        "| variant | role in settings | PPO steps | expected return (mean +- std, 10 episodes) | paper Table 4 |",
        "|---|---|---|---|---|",
    ]
    for v in vs:
        meta_path = experts_dir() / v.name / "meta.json"
        roles, paper = [], []
        for s in SETTINGS.values():
            if v == s.imitator:
                roles.append(f"{s.name} imitator")
            for d in s.demonstrators:
                if v == d.variant:
                    roles.append(f"{s.name} {d.name}")
                    if s.paper_demo_return:
                        paper.append(f"{s.paper_demo_return:g}")
        if meta_path.is_file():
            m = json.loads(meta_path.read_text())
            trained = f"{m['steps']:,} | {m['return_mean']:.1f} +- {m['return_std']:.1f}"
        else:
            trained = "not trained | "
        rows.append(f"| {v.name} | {', '.join(roles)} | {trained} | {' / '.join(dict.fromkeys(paper))} |")
    return "\n".join(rows)
