"""Every seed derivation in one place: which seed feeds what.

A trial has one seed (``TrialConfig.seed``); everything random in it derives from that seed here,
and the demonstrations' own seeds are fixed so that every trial imitates the same data.

| what | seed |
|---|---|
| demonstrator k's episode i of draw K (``harness demos build``) | ``demonstration_seed(k, K) + i`` |
| the positive control's episodes (the imitator's own expert) | ``demonstration_seed(n_demonstrators, 0) + i`` |
| the trial's subset of a demonstrator's demonstrations | the trial seed (``DemonstrationSet.subset_indices``) |
| demonstrator k's f-MDP (training and scoring) | ``fmdp_seed(seed, k)`` |
| GAIfO (torch, numpy, the vectorised environments) | the trial seed |
| GAIfO's evaluation episode j; the point mass's ceiling episode j | ``EVAL_SEED_OFFSET + seed + j`` / ``EVAL_SEED_OFFSET + j`` (so trials of adjacent seeds share all but one of their 10 evaluation start states) |
| id_feas's random-exploration reference trajectories | ``seed + REFERENCE_SEED_OFFSET`` |
| SAIL's training episode k (warm-up and RL) | ``SAIL_ROLLOUT_SEED_OFFSET + seed + k`` |
| DCC's random episode k of the imitator (and its random actions) | ``DCC_RANDOM_SEED_OFFSET + seed + k`` |
| the acquisition's order of demonstrator k's demonstrations | ``acquisition_rng(seed, k)`` |
| a trained expert's evaluation episodes | ``EXPERT_EVAL_SEED + j`` |
"""

from __future__ import annotations

import numpy as np

DEMO_SEED = 0
"""Seed of the demonstrations themselves: fixed, so every trial imitates the same data."""

DEMONSTRATOR_STRIDE = 100_000
"""Episode seeds of demonstrator k start k times this after demonstrator 0's."""

DRAW_SEED_STRIDE = 10_000_000
"""Episode seeds of draw K start K times this after draw 0's (a demonstrator's count is far below it)."""

EVAL_SEED_OFFSET = 10_000
"""Evaluation episodes of the imitator start here (plus the trial seed), apart from training's."""

EXPERT_EVAL_SEED = 50_000
"""First evaluation episode of a freshly trained expert."""

REFERENCE_SEED_OFFSET = 10_007
"""id_feas's exploration trajectories: the trial seed plus this, apart from the model's own seed."""


SAIL_ROLLOUT_SEED_OFFSET = 20_000
"""SAIL's training episodes (warm-up and RL) reset with seeds from here plus the trial's."""

DCC_RANDOM_SEED_OFFSET = 30_000
"""DCC's random episodes of the imitator reset with seeds from here plus the trial's."""


def demonstration_seed(k: int, draw: int = 0) -> int:
    """The first episode seed of demonstrator k's demonstrations in draw ``draw``."""
    return DEMO_SEED + DEMONSTRATOR_STRIDE * k + DRAW_SEED_STRIDE * draw


def fmdp_seed(seed: int, k: int) -> int:
    """The f-MDP seed of the k-th demonstrator of a trial with ``seed``: a trial's seed fixes every
    f-MDP, whichever actor trains it."""
    return seed * 1000 + k


def acquisition_rng(seed: int, k: int) -> np.random.Generator:
    """The generator of the acquisition's order of demonstrator k's demonstrations."""
    return np.random.default_rng([seed, k])
