"""One trial as a Ray Tune function trainable: feasibility in parallel actors, then weighted GAIfO."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from algos.pipeline import baseline_weights, imitate, load_demonstrations, weights_from_scores
from envs import get_setting
from harness.config import METHODS_NEEDING_FEASIBILITY, Resources, TrialConfig
from harness.stages import score_all


def run_trial(
    cfg: TrialConfig,
    data_dir: Path,
    resources: Resources,
    report: Callable[[dict[str, Any]], None],
) -> dict[str, Any]:
    """Run one trial, calling ``report`` with each evaluation and once with the final summary."""
    setting = get_setting(cfg.setting)
    demos = load_demonstrations(setting, data_dir, cfg.demo_percentage, cfg.seed)
    scores: dict[str, np.ndarray] | None = None
    if cfg.method in METHODS_NEEDING_FEASIBILITY:
        scores = score_all(
            cfg.setting,
            demos,
            cfg.fmdp,
            cfg.seed,
            actor_cpus=resources.actor_cpus,
            max_actors=resources.max_actors,
        )
        weights = weights_from_scores(scores, cfg.weights)
    else:
        weights = baseline_weights(cfg.method, setting, demos)
    feas = {f"feasibility/{n}/mean_weight": float(np.mean(w)) for n, w in weights.items()}

    def on_eval(steps: int, ret: float) -> None:
        report({"eval/return": ret, "env_steps": steps, **feas})

    result = imitate(setting, demos, weights, cfg.gaifo, cfg.seed, on_eval=on_eval)
    final = {
        "eval/return": result.final_return,
        "eval/final_return": result.final_return,
        "eval/best_return": result.best_return,
        "env_steps": result.curve[-1][0],
        **feas,
        "weights_json": json.dumps(
            {
                "weights": {n: w.tolist() for n, w in weights.items()},
                "distances": {n: d.tolist() for n, d in scores.items()} if scores else None,
                "curve": result.curve,
            }
        ),
        "done": True,
    }
    report(final)
    return final


def tune_trainable(config: dict[str, Any]) -> None:
    """Tune entry point: ``config`` holds the trial dict, the data folder and the resources."""
    import torch
    from ray import tune

    torch.set_num_threads(1)
    cfg = TrialConfig.model_validate(config["trial"])
    run_trial(cfg, Path(config["data_dir"]), Resources.model_validate(config["resources"]), tune.report)
