"""Stage 1 end to end on Ray: demonstrators the imitator can follow must weigh more, every seed."""

from __future__ import annotations

import json

import numpy as np
import pytest
import ray

from algos.config import WeightConfig
from algos.pipeline import demonstrator_weights, excursions_for, load_demonstrations
from envs import get_setting
from harness import paths
from harness.config import make_trial_config
from harness.stage1 import actors_for, score_all
from tests.conftest import benchmark_module, run_cli


@pytest.mark.expensive(minutes=0.9)
@pytest.mark.parametrize("seed", [0])
def test_feasible_demonstrators_outweigh_infeasible_ones(ray_local, harness_home, seed):
    """With raw D and with D / E. The demo's claim test checks raw D on three more seeds
    (100-102), in its ours trials."""
    cfg = make_trial_config({"setting": "pointmass", "seed": seed})
    setting = get_setting("pointmass")
    demos = load_demonstrations(setting, paths.data_dir(), seed=seed)
    results = score_all("pointmass", demos, cfg.fmdp, seed)
    weights = demonstrator_weights({n: r.scores.distances for n, r in results.items()}, cfg.weights)
    mean = {n: float(np.mean(w)) for n, w in weights.items()}
    feasible = [d.name for d in setting.demonstrators if d.feasible]
    infeasible = [d.name for d in setting.demonstrators if not d.feasible]
    assert min(mean[n] for n in feasible) > max(mean[n] for n in infeasible), mean
    # D / E (weights.distance relative) must rank them the same way: the fast demonstrator moves
    # furthest, so dividing by how far each moves must not lift it above the feasible ones
    relative_cfg = WeightConfig(sigma="adaptive", distance="relative")
    relative = demonstrator_weights(
        {n: r.scores.distances for n, r in results.items()},
        relative_cfg,
        excursions_for(setting, demos, cfg.fmdp, relative_cfg),
    )
    mean = {n: float(np.mean(w)) for n, w in relative.items()}
    assert min(mean[n] for n in feasible) > max(mean[n] for n in infeasible), mean


@ray.remote(num_cpus=0.5)
def _twice_in_a_trials_group(demos, fmdp, seed):
    """Stage 1 twice in one placement group, as two trials that one reused trial process runs:
    the results of each and the actors each used (the first starts one, the second gets it)."""
    from harness import stage1

    out = []
    for _ in range(2):
        results = score_all("pointmass", demos, fmdp, seed, actor_cpus=0.5, max_actors=1, keep_actors=True)
        out.append((results, [a._actor_id.hex() for (_, _, actors) in stage1._KEPT for a in actors]))
    return out


@pytest.mark.expensive(minutes=0.45)
def test_same_seed_same_weights(ray_local, harness_home):
    """Also whichever actor trains which demonstrator: each in an actor of its own, or one actor
    for all four, one after another, or an actor that an earlier trial's stage 1 left up in the
    trial's placement group (``keep_actors``, a reused trial process)."""
    from ray.util.scheduling_strategies import PlacementGroupSchedulingStrategy

    cfg = make_trial_config({"setting": "pointmass", "seed": 4, "fmdp": {"steps": 1000}})
    demos = load_demonstrations(get_setting("pointmass"), paths.data_dir(), seed=4)
    a = score_all("pointmass", demos, cfg.fmdp, 4, actor_cpus=0.5, max_actors=4)
    group = ray.util.placement_group([{"CPU": 0.5}, {"CPU": 0.5}])
    ray.get(group.ready())
    try:
        strategy = PlacementGroupSchedulingStrategy(group, placement_group_capture_child_tasks=True)
        (b, first_actors), (c, second_actors) = ray.get(
            _twice_in_a_trials_group.options(scheduling_strategy=strategy).remote(demos, cfg.fmdp, 4)
        )
    finally:
        ray.util.remove_placement_group(group)
    assert len(first_actors) == 1 and second_actors == first_actors  # the second started none
    for n in a:
        assert a[n].trained and b[n].trained and c[n].trained  # no cache: all trained from scratch
        assert np.array_equal(a[n].scores.distances, b[n].scores.distances)
        assert np.array_equal(a[n].scores.distances, c[n].scores.distances)
    wa = demonstrator_weights({n: r.scores.distances for n, r in a.items()}, cfg.weights)
    wc = demonstrator_weights({n: r.scores.distances for n, r in c.items()}, cfg.weights)
    assert all(np.array_equal(wa[n], wc[n]) for n in wa)


@pytest.mark.expensive(minutes=0.65)
def test_cli_feasibility_json_format(tmp_path):
    proc = run_cli(["feasibility", "pointmass", "--steps", "2000", "--json"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["setting"] == "pointmass"
    names = [d["name"] for d in out["demonstrators"]]
    assert names == ["rotated", "weak", "fast", "ghost"]
    for d in out["demonstrators"]:
        assert set(d) >= {"name", "feasible", "n_trajectories", "mean_weight", "mean_distance", "cached"}
        assert d["cached"] is False
        assert 0 < d["mean_weight"] <= 1 and d["mean_distance"] >= 0
    assert [d["n_trajectories"] for d in out["demonstrators"]] == [
        d.count for d in get_setting("pointmass").demonstrators
    ]
    assert out["distance"] == "raw"
    # weighing D / E reuses the cached f-MDPs (the distance option is not in the key), without
    # Ray: a cluster address that nothing answers is never dialled
    args = ["feasibility", "pointmass", "--steps", "2000", "--json", "--distance", "relative"]
    proc = run_cli(args, tmp_path, env={"RAY_ADDRESS": "127.0.0.1:9"})
    assert proc.returncode == 0, proc.stderr
    rel = json.loads(proc.stdout)
    assert rel["distance"] == "relative"
    assert all(d["cached"] for d in rel["demonstrators"])
    assert [d["mean_distance"] for d in rel["demonstrators"]] == [d["mean_distance"] for d in out["demonstrators"]]
    assert [d["mean_weight"] for d in rel["demonstrators"]] != [d["mean_weight"] for d in out["demonstrators"]]


def test_actors_fit_the_cpus_unless_a_trial_says_how_many(ray_local):
    # ray_local has 2 CPUs
    assert actors_for(4, 1.0, None) == 2
    assert actors_for(4, 0.5, None) == 4
    assert actors_for(3, 0.25, None) == 3  # never more than the demonstrators
    assert actors_for(4, 4.0, None) == 1  # at least one, even when it must wait for CPUs
    assert actors_for(4, 0.125, 2) == 2  # a trial's max_actors is taken as it is
    assert actors_for(1, 0.125, 4) == 1


def test_the_ranking_reports_each_method_and_draw_of_a_file_in_a_row_of_its_own(tmp_path):
    ranking = benchmark_module("feasibility_ranking")

    def row(method, draw, seed, w_feasible):
        demonstrators = {
            "a": {"feasible": True, "mean_weight": w_feasible, "mean_distance": 1.0},
            "b": {"feasible": False, "mean_weight": 0.5, "mean_distance": 2.0},
        }
        return {"setting": "s", "method": method, "draw": draw, "seed": seed, "fmdp": {"steps": 10},
                "demonstrators": demonstrators, "ranked_by_weight": w_feasible > 0.5}  # fmt: skip

    rows = [row("ours", 1, 100, 0.9), row("ours", 1, 101, 0.8), row("ours-tuned", 1, 100, 0.1), row("ours", 0, 0, 0.2)]
    path = tmp_path / "ranking.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    body = ranking.report(str(path)).splitlines()[2:]
    assert [line.split(" | ")[1:3] for line in body] == [["ours", "1"], ["ours-tuned", "1"], ["ours", "0"]]
    assert "2 of 2 (100, 101)" in body[0] and "0 of 1 (100)" in body[1] and "a* 0.85" in body[0]
    # the rows of several files (runs of one benchmark split between them) pool as those of one
    first, second = tmp_path / "first.jsonl", tmp_path / "second.jsonl"
    first.write_text(json.dumps(rows[0]) + "\n")
    second.write_text("".join(json.dumps(r) + "\n" for r in rows[1:]))
    assert ranking.report(str(first), str(second)) == ranking.report(str(path))

    # two builds of the same demonstrations are never pooled: a row of its own per build, named by
    # the prefix of the digest that trial runs are tagged with; rows without digests: '-'
    from harness.provenance import build_id, provenance_tags

    def dataset_summary_of(sha):  # what provenance.dataset_summary records of a set, its hash and the rest
        return {"sha256": sha, "trajectories": 1, "transitions": 10, "obs_dim": 2, "mean_return": 0.0}

    old, new = {"a": "1" * 64, "b": "2" * 64}, {"a": "3" * 64, "b": "2" * 64}
    built = [
        {**row("ours", 1, 100, 0.9), "demonstrations_sha256": old},
        {**row("ours", 1, 101, 0.8), "demonstrations_sha256": new},
    ]
    built.append({**row("ours", 1, 102, 0.7), "demonstrations_sha256": dict(reversed(list(new.items())))})
    path.write_text("".join(json.dumps(r) + "\n" for r in [*built, rows[0]]))
    body = ranking.report(str(path)).splitlines()[2:]
    assert [line.split(" | ")[3] for line in body] == [build_id(old), build_id(new), "-"]
    assert "1 of 1 (100)" in body[0] and "2 of 2 (101, 102)" in body[1] and "1 of 1 (100)" in body[2]
    # the prefix of the tag a trial run on the same set carries
    tag = provenance_tags({"demonstrations": {"s": {d: dataset_summary_of(h) for d, h in new.items()}}}, "s")
    assert build_id(new) == tag["demonstrations_sha256"][:12] != build_id(old)
