"""Training the MuJoCo experts on Ray (one task per dynamics variant, both cores busy).

Experts live in ``experts/<variant>/`` (committed: a small policy, its observation statistics and
``meta.json`` with algorithm, budget and returns), trained with PPO (the default) or SAC
(``--algorithm sac``). Training again continues from the committed PPO expert, so a budget can be
raised in steps; ``--fresh`` starts over, and SAC always does (its replay buffer is not kept).
With several seeds, each seed trains a candidate (from the same committed expert, in parallel)
under ``experts/.candidates/`` and the one with the highest expected return replaces the
committed expert only if it beats it: one PPO seed is a lottery on these bodies (docs/GUIDE.md),
and this keeps the best ticket. Every call's candidates stay on record in the expert's meta.json
(``history``, oldest first; ``candidates`` and ``kept`` repeat the last call's), whichever expert
is kept.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import ray

from algos.experts import POLICY_FILE, ExpertConfig, continuation_problem, train_expert
from envs import SETTINGS, Variant, get_setting
from envs.settings import variants
from harness import paths

ALGORITHM_RECIPE: dict[str, dict[str, Any]] = {
    "ppo": {},
    # SB3's SAC defaults with rl-zoo's MuJoCo settings: 2x256 ReLU, one env, 1e4 random steps
    # first, raw observations and rewards
    "sac": {
        "algorithm": "sac",
        "n_envs": 1,
        "hidden": (256, 256),
        "activation": "relu",
        "batch_size": 256,
        "learning_starts": 10_000,
        "norm_obs": False,
        "norm_reward": False,
    },
}
"""Each expert algorithm's recipe (fields of ``algos.experts.ExpertConfig`` over its defaults)."""

RECIPE_BY_ENV: dict[str, dict[str, dict[str, Any]]] = {
    "ppo": {
        # its forward reward needs a long horizon, unscaled rewards and smaller minibatches (as in
        # rl-zoo); benchmarks/expert_recipe.py measures the difference
        "Swimmer": {"gamma": 0.9999, "norm_reward": False, "batch_size": 64},
    },
    "sac": {"Swimmer": {"gamma": 0.9999}},  # rl-zoo's Swimmer setting for SAC
}
"""Per algorithm, the fields an environment's recipe changes (keyed by the gym id's stem)."""


def experts_dir() -> Path:
    return paths.ROOT / "experts"


def variants_of(setting_names: list[str] | None) -> list[Variant]:
    """The distinct variants of these settings (all settings when None) that need trained
    experts: not those of the scripted settings (the point mass, the robot arm)."""
    out: dict[str, Variant] = {}
    for name in SETTINGS if setting_names is None else setting_names:
        s = get_setting(name)
        if "route" in s.imitator_expert:
            continue
        for v in (s.imitator, *(d.variant for d in s.demonstrators)):
            out.setdefault(v.name, v)
    return list(out.values())


def recipe(variant: Variant, steps: int, algorithm: str = "ppo") -> ExpertConfig:
    """The recipe of ``variant``'s expert with ``algorithm``: the algorithm's, then its env's."""
    if algorithm not in ALGORITHM_RECIPE:
        raise ValueError(f"unknown expert algorithm {algorithm!r} (known: {', '.join(ALGORITHM_RECIPE)})")
    env_fields = RECIPE_BY_ENV[algorithm].get(variant.name.split("-")[0], {})
    return ExpertConfig(steps=steps, **{**ALGORITHM_RECIPE[algorithm], **env_fields})


def continuation_problems(vs: list[Variant], algorithm: str) -> list[str]:
    """Why training these variants' committed experts further with ``algorithm`` cannot work
    (``algos.experts.continuation_problem``), one line per expert that cannot be continued."""
    return [p for v in vs if (p := continuation_problem(experts_dir() / v.name, algorithm))]


@ray.remote(num_cpus=1)
def _train(variant_name: str, folder: str, steps: int, seed: int, resume: bool, algorithm: str) -> dict[str, Any]:
    import torch

    torch.set_num_threads(1)
    v = variants()[variant_name]
    meta = train_expert(v.make, Path(folder), recipe(v, steps, algorithm), seed=seed, resume=resume)
    return {"variant": variant_name, **meta}


def train_all(
    vs: list[Variant],
    steps: int,
    resume: bool = True,
    on_done: Any = None,
    seeds: list[int] | tuple[int, ...] = (0,),
    candidates: bool | None = None,
    algorithm: str = "ppo",
) -> list[dict[str, Any]]:
    """Train every variant's expert with ``algorithm``'s recipe (one Ray task each); ``on_done``
    gets each task's meta.

    ``candidates`` (default: with two or more seeds): one candidate per seed and variant, the best
    kept only if it beats the committed expert (``keep_best``), and the kept experts' metas
    returned; otherwise the expert is trained in place and each trained expert's meta returned."""
    call = {"algorithm": algorithm, "fresh": not resume}
    if not (len(seeds) >= 2 if candidates is None else candidates):
        before = {v.name: _meta(experts_dir() / v.name) for v in vs}
        refs = [_train.remote(v.name, str(experts_dir() / v.name), steps, seeds[0], resume, algorithm) for v in vs]
        trained = _gather(refs, on_done)
        for meta in trained:  # trained in place: this expert is kept whatever it returns
            folder = experts_dir() / meta["variant"]
            outcome: dict[str, Any] = {
                "candidates": [_candidate(meta)],
                "kept": f"seed {meta['seed']} (trained in place)",
            }
            stored = {k: v for k, v in meta.items() if k != "variant"}
            stored.update(outcome, history=[*_history(before[meta["variant"]]), {**call, **outcome}])
            (folder / "meta.json").write_text(json.dumps(stored, indent=2))
            meta.update(stored)
        return trained
    pool = experts_dir() / ".candidates"
    folders_of: dict[str, list[Path]] = {}
    refs = []
    for v in vs:
        committed = experts_dir() / v.name
        for s in seeds:
            folder = pool / f"{v.name}-seed{s}"
            if folder.exists():
                shutil.rmtree(folder)
            if resume and (committed / POLICY_FILE).is_file():
                shutil.copytree(committed, folder)  # every candidate continues the same committed expert
            folders_of.setdefault(v.name, []).append(folder)
            refs.append(_train.remote(v.name, str(folder), steps, s, resume, algorithm))
    _gather(refs, on_done)
    kept = [keep_best(experts_dir() / name, folders, call) for name, folders in folders_of.items()]
    if pool.exists() and not any(pool.iterdir()):
        pool.rmdir()
    return kept


def _gather(refs: list[Any], on_done: Any) -> list[dict[str, Any]]:
    results = []
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        results.append(ray.get(done[0]))
        if on_done:
            on_done(results[-1])
    return results


def _meta(folder: Path) -> dict[str, Any] | None:
    return json.loads((folder / "meta.json").read_text()) if (folder / "meta.json").is_file() else None


def _replaced(meta: dict[str, Any]) -> dict[str, Any]:
    """What the history records of an expert that a better candidate replaced."""
    return {k: meta[k] for k in ("algorithm", "steps", "seed", "return_mean") if k in meta}


def _candidate(meta: dict[str, Any]) -> dict[str, Any]:
    return {"seed": meta["seed"], "return_mean": meta["return_mean"], "steps": meta["steps"]}


def _history(meta: dict[str, Any] | None) -> list[dict[str, Any]]:
    """The candidates of every earlier call on this expert, oldest first: its ``history``, or
    for a meta.json written before histories were kept, its last call's ``candidates``."""
    if meta is None:
        return []
    if "history" in meta:
        return list(meta["history"])
    if "candidates" in meta:
        return [{"candidates": meta["candidates"], "kept": meta.get("kept")}]
    return []


def keep_best(folder: Path, candidates: list[Path], call: dict[str, Any] | None = None) -> dict[str, Any]:
    """Replace the expert in ``folder`` by the candidate with the highest expected return if it
    beats the one there (or there is none), record every candidate's seed and return in the kept
    expert's meta.json (``candidates``, and appended to ``history`` with ``call``: how they were
    trained, and ``replaced``: the algorithm, steps, seed and return of the expert it replaced),
    and remove the candidates. Returns the kept meta (``kept``: which)."""
    metas = [(json.loads((c / "meta.json").read_text()), c) for c in candidates]
    best_meta, best = max(metas, key=lambda mc: mc[0]["return_mean"])
    record = [_candidate(m) for m, _ in metas]
    current = _meta(folder)
    history = _history(current)
    if current is None or best_meta["return_mean"] > current["return_mean"]:
        kept = {"candidates": record, "kept": f"seed {best_meta['seed']}"}
        replaced = {} if current is None else {"replaced": _replaced(current)}
        meta = {**best_meta, **kept, "history": [*history, {**(call or {}), **kept, **replaced}]}
        (best / "meta.json").write_text(json.dumps(meta, indent=2))
        old = folder.with_name(folder.name + ".old.tmp")
        if folder.exists():
            folder.rename(old)
        best.rename(folder)
        if old.exists():
            shutil.rmtree(old)
    else:
        kept = {"candidates": record, "kept": "the committed expert (no candidate beat it)"}
        meta = {**current, **kept, "history": [*history, {**(call or {}), **kept}]}
        (folder / "meta.json").write_text(json.dumps(meta, indent=2))
    for c in candidates:
        if c.exists():
            shutil.rmtree(c)
    return {"variant": folder.name, **meta}


def expert_rows(vs: list[Variant]) -> list[dict[str, Any]]:
    """Each expert's roles in the settings, algorithm, budget and expected return beside the
    paper's Table 4 (None where not trained)."""
    import json

    rows = []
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
                        paper.append(float(s.paper_demo_return))
        m = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
        rows.append(
            {
                "variant": v.name,
                "roles": roles,
                "algorithm": m.get("algorithm"),
                "steps": m.get("steps"),
                "return_mean": m.get("return_mean"),
                "return_std": m.get("return_std"),
                "paper_table4": list(dict.fromkeys(paper)),
            }
        )
    return rows


def table(vs: list[Variant]) -> str:
    """Markdown: each expert's role, budget (steps and algorithm) and expected return beside the
    paper's Table 4."""
    rows = [
        "| variant | role in settings | training steps | expected return (mean +- std, 10 episodes) | paper Table 4 |",
        "|---|---|---|---|---|",
    ]
    for r in expert_rows(vs):
        trained = (
            f"{r['steps']:,} {str(r['algorithm']).upper()} | {r['return_mean']:.1f} +- {r['return_std']:.1f}"
            if r["steps"] is not None
            else "not trained | "
        )
        paper = " / ".join(f"{x:g}" for x in r["paper_table4"])
        rows.append(f"| {r['variant']} | {', '.join(r['roles'])} | {trained} | {paper} |")
    return "\n".join(rows)
