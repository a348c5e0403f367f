"""The f-MDP cache: keyed by content, trains a key once, also under concurrent trials (real Ray)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import ray
from mlflow.tracking import MlflowClient

from algos.config import FmdpConfig
from algos.pipeline import load_demonstrations
from algos.trial import stage1
from envs import get_setting
from harness import paths
from harness.cache import FmdpCache, fmdp_key, key_inputs
from harness.config import make_trial_config, sweep_spec_from_dict
from harness.stage1 import FmdpActor, ray_scorer, score_all
from harness.sweep import run_sweep

SETTING = get_setting("pointmass")
TINY_FMDP = {"steps": 600, "batch_steps": 200, "n_envs": 2}


def _key(demos, cfg, seed=0, name="rotated"):
    return fmdp_key(key_inputs(SETTING, name, demos, cfg, seed))


def test_key_changes_with_what_determines_the_fmdp_only(harness_home):
    demos = load_demonstrations(SETTING, paths.data_dir())["rotated"]
    cfg = FmdpConfig(**TINY_FMDP)
    base = _key(demos, cfg)
    assert base == _key(demos, FmdpConfig(**TINY_FMDP))
    assert base == _key(demos, cfg.model_copy(update={"score_batch": 7}))  # speed only
    for changed in (
        _key(demos, cfg, seed=1),
        _key(demos, cfg, name="weak"),
        _key(demos, cfg.model_copy(update={"steps": 601})),
        _key(demos, cfg.model_copy(update={"gamma_f": 0.95})),
        _key(demos, cfg.model_copy(update={"rl": "ppo"})),
        _key(demos, cfg.model_copy(update={"learning_rate": 3e-4})),
        _key(demos, cfg.model_copy(update={"windows": 3})),
        _key(demos, cfg.model_copy(update={"episode_end": "terminated"})),
        _key(demos, cfg.model_copy(update={"conditioning": "time", "time_along": "episode"})),
        _key(demos.subset(0.5, seed=0), cfg),
    ):
        assert changed != base
    # an option added later is keyed only away from its default, so earlier entries stay valid
    assert "windows" not in key_inputs(SETTING, "rotated", demos, cfg, 0)["fmdp"]
    assert key_inputs(SETTING, "rotated", demos, cfg.model_copy(update={"windows": 3}), 0)["fmdp"]["windows"] == 3
    assert not {"episode_end", "time_along"} & set(key_inputs(SETTING, "rotated", demos, cfg, 0)["fmdp"])
    # an option whose scoring changed keys its revision: entries scored before are not read
    massed = key_inputs(SETTING, "rotated", demos, cfg.model_copy(update={"unequal_lengths": "mass"}), 0)["fmdp"]
    assert massed["unequal_lengths"] == "mass" and massed["unequal_lengths_revision"] == 2
    lasted = key_inputs(SETTING, "rotated", demos, cfg.model_copy(update={"unequal_lengths": "last"}), 0)["fmdp"]
    assert "unequal_lengths_revision" not in lasted
    # what t/T measures changes nothing without t/T: one entry
    assert base == _key(demos, cfg.model_copy(update={"time_along": "episode"}))
    timed = cfg.model_copy(update={"conditioning": "time"})
    assert _key(demos, timed) != _key(demos, timed.model_copy(update={"time_along": "episode"}))


@pytest.mark.expensive(minutes=0.25)
def test_second_identical_request_trains_nothing(ray_local, harness_home):
    cfg = make_trial_config({"setting": "pointmass", "seed": 2, "fmdp": TINY_FMDP})
    demos = load_demonstrations(SETTING, paths.data_dir(), seed=2)
    cache = FmdpCache(paths.fmdp_cache_dir())
    first = score_all("pointmass", demos, cfg.fmdp, 2, cache=cache)
    assert all(r.trained for r in first.values())
    assert len(cache.trainings()) == 4
    second = score_all("pointmass", demos, cfg.fmdp, 2, cache=cache)
    assert not any(r.trained for r in second.values())
    assert len(cache.trainings()) == 4
    for n in first:
        assert first[n].key == second[n].key
        assert np.array_equal(first[n].scores.distances, second[n].scores.distances)
        entry = cache.entry(first[n].key)
        assert {p.name for p in entry.iterdir()} == {"scores.npz", "policy.zip", "meta.json"}
        meta = json.loads((entry / "meta.json").read_text())
        assert meta["inputs"]["demonstrator"] == n and meta["inputs"]["fmdp"]["steps"] == 600
    assert not [p for p in cache.root.iterdir() if p.name.startswith(".tmp")]


@pytest.mark.expensive(minutes=0.2)
def test_concurrent_requests_for_one_key_train_it_once(ray_local, harness_home):
    demos = load_demonstrations(SETTING, paths.data_dir())["weak"]
    cfg = FmdpConfig(**{**TINY_FMDP, "steps": 3000})
    inputs = key_inputs(SETTING, "weak", demos, cfg, 5)
    key = fmdp_key(inputs)
    root = str(paths.fmdp_cache_dir())
    actors = [FmdpActor.options(num_cpus=0.5).remote() for _ in range(2)]
    out = ray.get([a.score.remote("pointmass", demos, cfg, 5, root, key, inputs) for a in actors])
    assert sorted(trained for _, trained in out) == [False, True]
    assert np.array_equal(out[0][0].distances, out[1][0].distances)
    assert [t["key"] for t in FmdpCache(paths.fmdp_cache_dir()).trainings()] == [key]


@pytest.mark.expensive(minutes=0.6)
def test_sweep_of_sigmas_and_percentages_trains_each_fmdp_once_with_train_on_all(ray_local, harness_home):
    spec = sweep_spec_from_dict(
        {
            "experiment": "cache-grid",
            "base": {
                "setting": "pointmass",
                "seed": 1,
                "fmdp": {**TINY_FMDP, "train_on": "all"},
                "gaifo": {"steps": 200, "batch_steps": 100, "n_envs": 1, "eval_every": 1, "eval_episodes": 1},
            },
            "grid": {"weights.sigma": [1.0, "adaptive"], "demo_percentage": [50, 100]},
        }
    )
    outcomes, metrics, _ = run_sweep(spec, verbose=0)
    assert len(outcomes) == 4 and metrics["summary/trials_failed"] == 0
    keys = [t["key"] for t in FmdpCache(paths.fmdp_cache_dir()).trainings()]
    # train_on 'all': one f-MDP per demonstrator serves every percentage and every sigma
    assert len(keys) == 4 and len(set(keys)) == 4
    client = MlflowClient(paths.tracking_uri())
    exp = client.get_experiment_by_name("cache-grid")
    runs = [r for r in client.search_runs([exp.experiment_id]) if r.data.tags.get("role") != "analysis"]
    assert len(runs) == 4
    assert sum(r.data.metrics["feasibility/fmdp_trained"] for r in runs) == 4
    assert sum(r.data.metrics["feasibility/fmdp_cached"] for r in runs) == 12
    for r in runs:  # each trial weighs its own subset: 50% of 10 and 100 trajectories, or all
        art = json.loads(open(client.download_artifacts(r.info.run_id, "feasibility.json")).read())
        n = 5 if r.data.params["demo_percentage"] == "50.0" else 10
        assert len(art["weights"]["rotated"]) == len(art["distances"]["rotated"]) == n


@pytest.mark.expensive(minutes=0.3)
def test_percentage_subsets_train_their_own_fmdps_by_default(ray_local, harness_home):
    cfg = make_trial_config({"setting": "pointmass", "fmdp": TINY_FMDP})
    assert cfg.fmdp.train_on == "subset"
    full = load_demonstrations(SETTING, paths.data_dir())
    cache = FmdpCache(paths.fmdp_cache_dir())
    for fraction in (0.5, 1.0, 0.5):
        d, results = stage1("pointmass", full, fraction, 0, cfg.fmdp, ray_scorer(cache))
        assert len(d["ghost"]) == (50 if fraction == 0.5 else 100)
        # trained on the subset alone: the entry's demonstrations are the subset's
        assert results["ghost"].scores.distances.shape == (len(d["ghost"]),)
    assert len(cache.trainings()) == 8  # 2 subsets x 4 demonstrators; the repeated 50% is cached
    all_cfg = cfg.fmdp.model_copy(update={"train_on": "all"})
    d_all, _ = stage1("pointmass", full, 0.5, 0, all_cfg, ray_scorer(cache))
    d_full, _ = stage1("pointmass", full, 1.0, 0, all_cfg, ray_scorer(cache))
    idx = full["ghost"].subset_indices(0.5, 0)
    assert np.array_equal(d_all["ghost"], d_full["ghost"][idx])  # the subset's scores, picked
    # the 100% set is the same for both values: train_on 'all' reused the subset rule's entries
    assert len(cache.trainings()) == 8


def _scores(value: float):
    from algos.fmdp import Scores

    return Scores(
        distances=np.full(3, value),
        sim_steps=10,
        example_index=0,
        example_rollout=np.zeros((2, 2)),
        example_demo=np.zeros((2, 2)),
    )


def test_a_broken_entry_is_a_miss_set_aside_and_retrained(tmp_path):
    """A truncated scores file, an entry folder without one and a dead writer's temporary folder:
    each key is retrained once, the broken entry kept under broken/, nothing left behind."""
    from harness.cache import FmdpCache

    cache = FmdpCache(tmp_path)
    calls = []

    def train(value):
        def run():
            calls.append(value)
            return _scores(value), None

        return run

    key = "a" * 64
    assert cache.get_or_train(key, {}, train(1.0))[1] is True
    scores_file = cache.entry(key) / "scores.npz"
    scores_file.write_bytes(scores_file.read_bytes()[:40])  # truncated by a crash or a full disk
    assert cache.get(key) is None
    got, trained = cache.get_or_train(key, {}, train(2.0))
    assert trained and np.all(got.distances == 2.0) and np.all(cache.get(key).distances == 2.0)
    assert len(list((tmp_path / "broken").iterdir())) == 1
    other = "b" * 64
    cache.entry(other).mkdir()  # a folder without its scores (a copy that stopped half way)
    (tmp_path / f".tmp-{other[:12]}-dead").mkdir()  # a killed writer's temporary folder
    got, trained = cache.get_or_train(other, {}, train(3.0))
    assert trained and np.all(got.distances == 3.0)
    assert not list(tmp_path.glob(".tmp-*")) and calls == [1.0, 2.0, 3.0]
    assert cache.get_or_train(other, {}, train(4.0))[1] is False  # and now a hit


IMITATOR_DEFINITIONS = {
    "halfcheetah-first": "74628835c7427eaa",
    "halfcheetah-second": "74628835c7427eaa",
    "hopper": "1eb535f557b3b30a",
    "panda": "8a68a3fb35612747",
    "pointmass": "b5ec9b52e94dad43",
    "swimmer": "7a1b2cb801b18eba",
    "walker2d-first": "7b05ca8873f772a7",
    "walker2d-second": "01290ea45cab9604",
}
"""Per setting, a digest of what builds its imitator beyond what the cache key hashes (its entry
point, its keyword arguments, its episode limit), for cache version 1."""


def test_an_imitators_definition_changes_only_with_the_cache_version():
    """The key hashes the imitator's name and its parameters for people, not how it is built: a
    change there under the same name would serve the old f-MDPs' scores. So such a change must come
    with a new CACHE_VERSION (and the digests here recomputed), which retrains every entry."""
    import hashlib

    from envs import SETTINGS
    from harness.cache import CACHE_VERSION

    digests = {}
    for name, setting in sorted(SETTINGS.items()):
        v = setting.imitator
        definition = {"entry_point": v.entry_point, "kwargs": dict(v.kwargs), "max_episode_steps": v.max_episode_steps}
        digests[name] = hashlib.sha256(json.dumps(definition, sort_keys=True, default=str).encode()).hexdigest()[:16]
    assert (CACHE_VERSION, digests) == (1, IMITATOR_DEFINITIONS), (
        "an imitator's definition changed: raise harness.cache.CACHE_VERSION and record the new digests here"
    )
