"""Stage 1 in parallel: Ray actors, one per demonstrator up to the CPUs, train and score f-MDPs.

With a cache (harness.cache), the driver reads every entry that exists before starting any actor;
an actor takes the entry's lock, so two trials that miss the same key at once train it once.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import ray

from algos.config import FmdpConfig
from algos.demonstrations import DemonstrationSet
from algos.fmdp import Scores
from algos.seeds import fmdp_seed
from algos.trial import Stage1Result, Stage1Scorer
from envs import get_setting
from harness.cache import FmdpCache, fmdp_key, key_inputs


def _train_and_score(setting: str, demos: DemonstrationSet, config: FmdpConfig, seed: int) -> tuple[Scores, object]:
    from algos.pipeline import score_demonstrator

    return score_demonstrator(get_setting(setting), demos, config, seed)


@ray.remote
class FmdpActor:
    """Trains f-MDP policies; one torch thread, so actors sharing cores do not fight."""

    def __init__(self) -> None:
        import torch

        torch.set_num_threads(1)

    def score(
        self,
        setting: str,
        demos: DemonstrationSet,
        config: FmdpConfig,
        seed: int,
        cache_root: str | None,
        key: str,
        inputs: dict,
    ) -> tuple[Scores, bool]:
        if cache_root is None:
            scores, _ = _train_and_score(setting, demos, config, seed)
            return scores, True
        return FmdpCache(Path(cache_root)).get_or_train(
            key, inputs, lambda: _train_and_score(setting, demos, config, seed)
        )


def actors_for(n_demonstrators: int, actor_cpus: float, max_actors: int | None) -> int:
    """How many actors train ``n_demonstrators`` f-MDPs: one per demonstrator, up to ``max_actors``.

    ``max_actors`` None (outside a trial): as many as the cluster's CPUs hold at ``actor_cpus``
    each, so the local 2-CPU Ray trains two at a time and a cluster one per demonstrator.
    """
    if max_actors is None:
        max_actors = int(ray.cluster_resources().get("CPU", 0.0) / actor_cpus + 1e-9)
    return max(1, min(max_actors, n_demonstrators))


def score_all(
    setting: str,
    demos: Mapping[str, DemonstrationSet],
    config: FmdpConfig,
    seed: int,
    *,
    cache: FmdpCache | None = None,
    actor_cpus: float = 1.0,
    max_actors: int | None = None,
    progress: Callable[[str], None] | None = None,
    start_ray: Callable[[], object] | None = None,
    keep_actors: bool = False,
) -> dict[str, Stage1Result]:
    """Stage 1 for every demonstrator, one actor per demonstrator up to ``max_actors`` at once.

    When there are more demonstrators than actors, a free actor takes the next one (more actors
    than CPUs would time-slice the CPUs and start more processes; BENCHMARKS.md, Stage 1
    parallelism). Inside a Tune trial the actors land in the trial's placement group (its bundles
    must hold them); outside one they take ``actor_cpus`` from the cluster, and ``max_actors``
    None fits them to its CPUs (``actors_for``). Demonstrator k trains with seed
    ``seeds.fmdp_seed(seed, k)`` whichever actor trains it. ``start_ray``, where given, is called
    before the first actor starts, and only if one must: a command whose f-MDPs are all in the
    cache then answers without starting Ray. ``keep_actors``, inside a placement group (a Tune
    trial whose process runs the next trial too): the actors stay up, idle, once stage 1 is done,
    and that next trial's stage 1 uses them instead of starting new ones.
    """
    s = get_setting(setting)
    names = list(demos)
    keys, inputs, out = {}, {}, {}
    for k, name in enumerate(names):
        inputs[name] = key_inputs(s, name, demos[name], config, fmdp_seed(seed, k))
        keys[name] = fmdp_key(inputs[name])
        found = cache.get(keys[name]) if cache else None
        if found is not None:
            out[name] = Stage1Result(found, keys[name], trained=False)
            if progress:
                progress(name)
    queue = [(k, n) for k, n in enumerate(names) if n not in out]
    if queue:
        if start_ray is not None:
            start_ray()
        n_actors = actors_for(len(queue), actor_cpus, max_actors)
        group = ray.util.get_current_placement_group() if keep_actors else None
        kept = _take_kept(group, actor_cpus)
        actors = kept[:n_actors] + [
            FmdpActor.options(num_cpus=actor_cpus).remote()  # type: ignore[attr-defined]
            for _ in range(n_actors - len(kept))
        ]
        spare = kept[n_actors:]
        root = str(cache.root) if cache else None
        ok = False
        try:
            pending: dict[ray.ObjectRef, tuple[str, ray.actor.ActorHandle]] = {}
            free = list(actors)
            while queue or pending:
                while queue and free:
                    k, name = queue.pop(0)
                    actor = free.pop()
                    ref: ray.ObjectRef = actor.score.remote(
                        setting, demos[name], config, fmdp_seed(seed, k), root, keys[name], inputs[name]
                    )
                    pending[ref] = (name, actor)
                done, _ = ray.wait(list(pending), num_returns=1)
                name, actor = pending.pop(done[0])
                scores, trained = ray.get(done[0])
                out[name] = Stage1Result(scores, keys[name], trained)
                free.append(actor)
                if progress:
                    progress(name)
            ok = True
        finally:
            if ok and group is not None:
                _KEPT.append((group.id.hex(), actor_cpus, actors + spare))
            else:
                for a in actors + spare:
                    ray.kill(a)
    return {n: out[n] for n in names}


_KEPT: list[tuple[str, float, list[ray.actor.ActorHandle]]] = []
"""Inside a Tune trial: at most one entry, the f-MDP actors this process started in its placement
group (the group's id, their CPUs, the handles), kept for the next trial that the process runs in
the same group (``resources.reuse_processes``). They end with the process, which owns them."""


def _take_kept(group: object | None, actor_cpus: float) -> list[ray.actor.ActorHandle]:
    """The actors kept in ``group`` at ``actor_cpus`` (taken out of the keep); actors kept in
    another group or at other CPUs are ended."""
    if group is None or not _KEPT:
        return []
    key, cpus, actors = _KEPT.pop()
    if key == group.id.hex() and cpus == actor_cpus:  # type: ignore[attr-defined]
        return actors
    for a in actors:
        ray.kill(a)
    return []


def ray_scorer(
    cache: FmdpCache | None = None,
    actor_cpus: float = 1.0,
    max_actors: int | None = None,
    progress: Callable[[str], None] | None = None,
    start_ray: Callable[[], object] | None = None,
    keep_actors: bool = False,
) -> Stage1Scorer:
    """``score_all`` with these options, as the stage-1 scorer of algos.trial."""

    def score(
        setting: str, demos: Mapping[str, DemonstrationSet], config: FmdpConfig, seed: int
    ) -> dict[str, Stage1Result]:
        return score_all(
            setting,
            demos,
            config,
            seed,
            cache=cache,
            actor_cpus=actor_cpus,
            max_actors=max_actors,
            progress=progress,
            start_ray=start_ray,
            keep_actors=keep_actors,
        )

    return score
