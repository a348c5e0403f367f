"""Stage 1 in parallel: one Ray actor per demonstrator trains its f-MDP and scores its trajectories."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import ray

from algos.config import FmdpConfig
from algos.demonstrations import DemonstrationSet
from envs import get_setting


@ray.remote
class FmdpActor:
    """Trains f-MDP policies; one torch thread, so actors sharing cores do not fight."""

    def __init__(self) -> None:
        import torch

        torch.set_num_threads(1)

    def score(self, setting: str, demos: DemonstrationSet, config: FmdpConfig, seed: int) -> np.ndarray:
        from algos.pipeline import score_demonstrator

        return score_demonstrator(get_setting(setting), demos, config, seed)


def score_all(
    setting: str,
    demos: Mapping[str, DemonstrationSet],
    config: FmdpConfig,
    seed: int,
    *,
    actor_cpus: float = 0.5,
    max_actors: int = 4,
    progress: Callable[[str], None] | None = None,
) -> dict[str, np.ndarray]:
    """D per demonstrator, the demonstrators spread over at most ``max_actors`` actors.

    Inside a Tune trial the actors land in the trial's placement group (its bundles must hold
    them); outside one they take ``actor_cpus`` from the cluster. Demonstrator k trains with seed
    ``seed * 1000 + k``, so each f-MDP has its own stream and a trial's seed fixes them all.
    """
    names = list(demos)
    n_actors = max(1, min(max_actors, len(names)))
    actors = [FmdpActor.options(num_cpus=actor_cpus).remote() for _ in range(n_actors)]
    try:
        pending = {}
        queue = list(enumerate(names))
        scores: dict[str, np.ndarray] = {}
        free = list(actors)
        while queue or pending:
            while queue and free:
                k, name = queue.pop(0)
                actor = free.pop()
                ref = actor.score.remote(setting, demos[name], config, seed * 1000 + k)
                pending[ref] = (name, actor)
            done, _ = ray.wait(list(pending), num_returns=1)
            name, actor = pending.pop(done[0])
            scores[name] = ray.get(done[0])
            free.append(actor)
            if progress:
                progress(name)
        return {n: scores[n] for n in names}
    finally:
        for a in actors:
            ray.kill(a)
