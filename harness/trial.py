"""One trial as a Ray Tune function trainable: feasibility in parallel actors, then stage 2 (weighted
GAIfO or the goal VAE)."""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np

from algos.imitation import checkpoint_curve, has_checkpoint, set_aside_unreadable
from algos.pipeline import load_demonstrations
from algos.trial import (
    METHODS,
    Stage1Result,
    Stage1Scorer,
    TrialConfig,
    TrialWeights,
    canonical_trial,
    trial_weights,
)
from algos.trial import run_trial as run_algos_trial
from envs import get_setting
from harness.acquisition import acquire
from harness.cache import FmdpCache
from harness.config import Resources, resolve_trial
from harness.provenance import process_commit
from harness.results import (
    BEST_RETURN,
    DETAIL,
    DONE,
    ENV_STEPS,
    EVAL_RETURN,
    EVAL_SUCCESS,
    FINAL_RETURN,
    FINAL_SUCCESS,
    FMDP_CACHED,
    FMDP_TRAINED,
    REPLAYED,
    RESUMED_CURVE,
    TRAIN_PREFIX,
    acquired_key,
    mean_weight_key,
    training_columns,
)
from harness.stage1 import ray_scorer

EXAMPLE_STEPS = 200
"""Steps of the example f-MDP rollout a trial reports per demonstrator (for its plot)."""
TUNE_CHECKPOINT_EVERY = 60.0
"""Seconds between the copies of a sweep trial's checkpoint that it hands to Tune (its own
progress folder is written at every evaluation)."""


def stage1_record(results: Mapping[str, Stage1Result]) -> dict[str, Any]:
    """What a trial reports of stage 1 beyond the weights: cache keys and one example rollout each."""
    return {
        n: {
            "cache_key": r.key,
            "trained": r.trained,
            "example_index": r.scores.example_index,
            "example_rollout": r.scores.example_rollout[: EXAMPLE_STEPS + 1].tolist(),
            "example_demo": r.scores.example_demo[: EXAMPLE_STEPS + 1].tolist(),
        }
        for n, r in results.items()
    }


def _feasibility_estimate(
    cfg: TrialConfig, scorer: Stage1Scorer
) -> Callable[[dict[str, Any]], dict[str, float]] | None:
    """Mean weight per demonstrator of a few demonstrations, by the trial's own method (for the
    acquisition); None for methods that define no feasibility (gail, oracle)."""
    if not METHODS[cfg.method].estimates_feasibility:
        return None

    def estimate(initial: dict[str, Any]) -> dict[str, float]:
        return {n: float(np.mean(w)) for n, w in trial_weights(cfg, initial, scorer).weights.items()}

    return estimate


def run_trial(
    cfg: TrialConfig,
    data_dir: Path,
    resources: Resources,
    report: Callable[[dict[str, Any]], None],
    cache_dir: Path | None = None,
    checkpoint_dir: Path | None = None,
) -> dict[str, Any]:
    """Run one trial (algos.trial.run_trial, stage 1 on Ray actors), calling ``report`` with each
    evaluation and once with the final summary (the metric names of harness.results).

    ``cache_dir``: the f-MDP cache (harness.cache) to read and fill; None trains every f-MDP.
    ``checkpoint_dir``: GAIfO's checkpoint, written after every evaluation (before ``report``)
    and resumed from if one is there; stage 1 is then read back from the cache.
    """
    commit = process_commit()  # the code this process runs, whatever is committed before the trial ends
    setting = get_setting(cfg.setting)
    full = load_demonstrations(setting, data_dir, draw=cfg.demo_draw)
    scorer = ray_scorer(
        FmdpCache(cache_dir) if cache_dir else None,
        resources.actor_cpus,
        resources.max_actors,
        keep_actors=resources.reuse_processes,
    )
    acquisition: dict[str, Any] | None = None
    feas: dict[str, float] = {}
    if cfg.acquisition is not None:  # from here on the acquired sets are all the trial has
        full, acquisition = acquire(full, cfg.acquisition, cfg.seed, _feasibility_estimate(cfg, scorer))
        acquired = cast(dict[str, int], acquisition["acquired_total"])
        feas.update({acquired_key(n): float(c) for n, c in acquired.items()})

    def on_weights(tw: TrialWeights) -> None:
        if tw.stage1 is not None:
            feas[FMDP_TRAINED] = float(sum(r.trained for r in tw.stage1.values()))
            feas[FMDP_CACHED] = float(sum(not r.trained for r in tw.stage1.values()))
        feas.update({mean_weight_key(n): float(np.mean(w)) for n, w in tw.weights.items()})

    # A resumed trial's first result carries the evaluations its checkpoint holds: the driver
    # may have died before it logged the last of them (MlflowTrialLogger fills that gap)
    restored = checkpoint_curve(checkpoint_dir) if checkpoint_dir is not None else []

    last_training: dict[str, float] = {}

    def on_eval(steps: int, ret: float, success: float | None, training: Mapping[str, float]) -> None:
        last_training.clear()
        last_training.update({TRAIN_PREFIX + name: value for name, value in training.items()})
        if steps < cfg.stage2_steps:  # the last evaluation is reported with the final result below, as one
            resumed = {RESUMED_CURVE: json.dumps(restored)} if restored else {}
            restored.clear()
            rate = {} if success is None else {EVAL_SUCCESS: success}
            report({EVAL_RETURN: ret, ENV_STEPS: steps, **rate, **feas, **last_training, **resumed})

    tw, result = run_algos_trial(cfg, full, scorer, on_eval, checkpoint_dir, on_weights)
    success = result.final_success
    final = {  # the last evaluation and the trial's summary in one result (a scheduler may stop here)
        EVAL_RETURN: result.final_return,
        FINAL_RETURN: result.final_return,
        BEST_RETURN: result.best_return,
        **({} if success is None else {EVAL_SUCCESS: success, FINAL_SUCCESS: success}),
        ENV_STEPS: result.curve[-1][0],
        **feas,
        **last_training,
        DETAIL: json.dumps(
            {
                "weights": {n: w.tolist() for n, w in tw.weights.items()},
                "distances": {n: d.tolist() for n, d in tw.distances.items()} if tw.distances else None,
                "method": cfg.method,
                "feasible": {d.name: d.feasible for d in setting.demonstrators},
                "fmdp": stage1_record(tw.stage1) if tw.stage1 is not None else None,
                "acquisition": acquisition,
                "curve": result.curve,
                "success_curve": result.success,
                "training": training_columns(result.training),
                "git_commit": commit,  # the code of the process that finished it (a resumed sweep's may differ)
            }
        ),
        DONE: True,
    }
    report(final)
    return final


def trial_key(trial: Mapping[str, Any]) -> str:
    """A name for one grid point: the sha256 of its trial config (``algos.trial.canonical_trial``:
    the same whether or not it was saved before a field existed; canonical JSON), 16 hex digits."""
    return hashlib.sha256(json.dumps(canonical_trial(trial), sort_keys=True).encode()).hexdigest()[:16]


FINAL_CHECKPOINT = ".checkpoint"
"""``<done dir>/<trial key>.checkpoint/``: a finished trial's last checkpoint (its trained policy,
observation statistics, discriminator, curve and, off-policy, its replay buffer, so that a sweep
with ``extends`` can go on from it), logged into its MLflow run, without the replay buffer, as
the ``checkpoint/`` artifact when the sweep ends."""


def keep_final_checkpoint(checkpoint_dir: Path, done_dir: Path, key: str) -> None:
    """Copy a finished trial's checkpoint beside its done marker, atomically."""
    if not has_checkpoint(checkpoint_dir) or not checkpoint_dir.is_dir():
        return
    done_dir.mkdir(parents=True, exist_ok=True)
    final = done_dir / f"{key}{FINAL_CHECKPOINT}"
    tmp = done_dir / f".{key}{FINAL_CHECKPOINT}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(checkpoint_dir, tmp)
    shutil.rmtree(final, ignore_errors=True)
    tmp.rename(final)


def remove_checkpoint(checkpoint_dir: Path) -> None:
    """A checkpoint folder and what ``save_checkpoint`` may have left beside it."""
    for suffix in ("", ".old", ".tmp"):
        shutil.rmtree(checkpoint_dir.with_name(checkpoint_dir.name + suffix), ignore_errors=True)


def write_done_marker(done_dir: Path, key: str, final: Mapping[str, Any]) -> None:
    """The finished trial's final result, written atomically (a temp file renamed)."""
    done_dir.mkdir(parents=True, exist_ok=True)
    tmp = done_dir / f".{key}.json.tmp"
    tmp.write_text(json.dumps(final))
    tmp.replace(done_dir / f"{key}.json")


def tune_trainable(config: dict[str, Any]) -> None:
    """Tune entry point: ``config`` holds the trial dict, the data folder, the f-MDP cache, the
    resources and the sweep's done-marker folder.

    A trial whose done marker exists (it finished, but the driver was killed before Tune saved
    that) reports its stored final result again and trains nothing.
    """
    import torch
    from ray import tune

    torch.set_num_threads(1)
    done_dir = Path(config["done_dir"]) if config.get("done_dir") else None
    trial = resolve_trial(config)
    key = trial_key(trial)
    if done_dir is not None and (done_dir / f"{key}.json").exists():
        tune.report({**json.loads((done_dir / f"{key}.json").read_text()), REPLAYED: True})
        return
    cfg = TrialConfig.model_validate(trial)
    cache = config.get("cache_dir")
    local = Path(tempfile.mkdtemp(prefix="harness-trial-"))
    # GAIfO writes its checkpoint after every evaluation into the sweep's progress folder (by
    # trial key): a resumed trial continues from its last evaluation, also when the driver died
    # before Tune's experiment snapshot (saved every 10 s or more) knew that checkpoint
    progress = Path(config["progress_dir"]) / key if config.get("progress_dir") else None
    checkpoint_dir = progress if progress is not None else local / "gaifo"
    restored = tune.get_checkpoint()
    if restored is not None and not has_checkpoint(checkpoint_dir):  # continue from Tune's last one
        with restored.as_directory() as d:
            shutil.rmtree(checkpoint_dir, ignore_errors=True)
            shutil.copytree(d, checkpoint_dir)
    unreadable = set_aside_unreadable(checkpoint_dir)
    if unreadable is not None:  # an older version's file, or a damaged one: this trial starts over
        print(f"harness: trial {key} starts afresh; its checkpoint is unreadable ({unreadable})", file=sys.stderr)

    last_tune_checkpoint = [float("-inf")]

    def report(metrics: dict[str, Any]) -> None:
        if metrics.get(DONE) and done_dir is not None:
            keep_final_checkpoint(checkpoint_dir, done_dir, key)  # before the marker that says it is done
            write_done_marker(done_dir, key, metrics)
            if progress is not None:  # here: the worker may be ended before run_trial returns
                remove_checkpoint(progress)
        # Tune's copy of the checkpoint (for a trial restarted where the progress folder is not
        # shared) at most every TUNE_CHECKPOINT_EVERY s: each one Tune keeps past num_to_keep
        # forces an experiment snapshot
        now = time.monotonic()
        due = progress is None or now - last_tune_checkpoint[0] >= TUNE_CHECKPOINT_EVERY
        if checkpoint_dir.exists() and not metrics.get(DONE) and due:
            last_tune_checkpoint[0] = now
            tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(str(checkpoint_dir)))
        else:
            tune.report(metrics)

    try:
        run_trial(
            cfg,
            Path(config["data_dir"]),
            Resources.model_validate(config["resources"]),
            report,
            Path(cache) if cache else None,
            checkpoint_dir,
        )
    finally:
        shutil.rmtree(local, ignore_errors=True)
    if progress is not None:  # finished (its done marker is written): the checkpoint is not needed
        remove_checkpoint(progress)
