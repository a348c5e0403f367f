"""`harness experts train --seeds`: one candidate per seed, the best expected return kept only if
it beats the committed expert; on hand-made folders, then with real PPO on Ray (a tiny budget)."""

from __future__ import annotations

import json

import pytest

from algos.experts import ExpertPolicy
from envs.settings import variants
from harness.expert_training import keep_best, train_all


def _expert(folder, seed, ret, tag):
    folder.mkdir(parents=True)
    (folder / "meta.json").write_text(json.dumps({"seed": seed, "return_mean": ret, "return_std": 0.0, "steps": 10}))
    (folder / "which").write_text(tag)


def test_the_best_candidate_replaces_a_worse_committed_expert_and_nothing_else_does(tmp_path):
    committed = tmp_path / "Hopper-gravity9.8"
    _expert(committed, 0, 5.0, "committed")
    cands = [tmp_path / ".candidates" / f"c{s}" for s in (1, 2, 3)]
    for c, (s, r) in zip(cands, ((1, 3.0), (2, 8.0), (3, 7.0))):
        _expert(c, s, r, f"seed{s}")
    meta = keep_best(committed, cands)
    assert (committed / "which").read_text() == "seed2" and meta["kept"] == "seed 2"
    on_disk = json.loads((committed / "meta.json").read_text())
    assert on_disk["return_mean"] == 8.0
    assert [(c["seed"], c["return_mean"]) for c in on_disk["candidates"]] == [(1, 3.0), (2, 8.0), (3, 7.0)]
    assert not any(c.exists() for c in cands) and not list(tmp_path.glob("*.tmp"))

    # none beats it: the committed expert stays, with the candidates on record
    for c, (s, r) in zip(cands[:2], ((4, 2.0), (5, 7.9))):
        _expert(c, s, r, f"seed{s}")
    meta = keep_best(committed, cands[:2], {"algorithm": "sac", "fresh": True})
    assert (committed / "which").read_text() == "seed2" and meta["kept"].startswith("the committed expert")
    on_disk = json.loads((committed / "meta.json").read_text())
    assert [c["seed"] for c in on_disk["candidates"]] == [4, 5]
    # both calls stay on record, oldest first, with how the second call trained
    assert [[c["seed"] for c in h["candidates"]] for h in on_disk["history"]] == [[1, 2, 3], [4, 5]]
    assert [h["kept"] for h in on_disk["history"]] == ["seed 2", meta["kept"]]
    assert on_disk["history"][1]["algorithm"] == "sac" and on_disk["history"][1]["fresh"] is True
    # the first call replaced the committed expert, and says what that one was
    assert on_disk["history"][0]["replaced"] == {"steps": 10, "seed": 0, "return_mean": 5.0}
    assert "replaced" not in on_disk["history"][1]

    # nothing committed yet: the best candidate becomes the expert
    fresh = tmp_path / "Hopper-gravity1"
    _expert(cands[0], 6, 1.0, "seed6")
    _expert(cands[1], 7, -1.0, "seed7")
    assert keep_best(fresh, cands[:2])["kept"] == "seed 6" and (fresh / "which").read_text() == "seed6"
    assert [[c["seed"] for c in h["candidates"]] for h in json.loads((fresh / "meta.json").read_text())["history"]] == [
        [6, 7]
    ]


def test_a_meta_written_before_histories_were_kept_starts_the_history_with_its_last_call(tmp_path):
    committed = tmp_path / "Walker2d-friction19.9"
    _expert(committed, 1, 5.0, "committed")
    meta = json.loads((committed / "meta.json").read_text())
    old_call = {"candidates": [{"seed": 6, "return_mean": 4.0, "steps": 10}], "kept": "the committed expert"}
    (committed / "meta.json").write_text(json.dumps({**meta, **old_call}))
    cand = tmp_path / ".candidates" / "c8"
    _expert(cand, 8, 6.0, "seed8")
    kept = keep_best(committed, [cand])
    assert kept["kept"] == "seed 8" and kept["history"] == [
        old_call,
        {"candidates": kept["candidates"], "kept": "seed 8", "replaced": {"steps": 10, "seed": 1, "return_mean": 5.0}},
    ]


@pytest.mark.expensive
def test_seeds_train_in_parallel_and_keep_the_best_real_expert(ray_local, harness_home):
    v = variants()["Hopper-gravity9.8"]
    kept = train_all([v], steps=2048, seeds=[0, 1])
    folder = harness_home / "experts" / v.name
    meta = json.loads((folder / "meta.json").read_text())
    assert [c["seed"] for c in meta["candidates"]] == [0, 1]
    assert meta["return_mean"] == max(c["return_mean"] for c in meta["candidates"]) == kept[0]["return_mean"]
    assert meta["steps"] == 2048 and ExpertPolicy(folder)(v.make().observation_space.sample()[None]).shape == (1, 3)
    assert not (harness_home / "experts" / ".candidates").exists()

    # again: both candidates continue the kept expert (4096 steps); the better of it and them stays
    before = meta["return_mean"]
    train_all([v], steps=2048, seeds=[2, 3])
    again = json.loads((folder / "meta.json").read_text())
    assert [c["steps"] for c in again["candidates"]] == [4096, 4096]
    assert again["return_mean"] == max(before, *(c["return_mean"] for c in again["candidates"]))
    assert again["steps"] == (2048 if again["kept"].startswith("the committed") else 4096)

    # one seed given as a candidate (the CLI's --seeds K): kept only if it beats the expert there
    best = again["return_mean"]
    train_all([v], steps=2048, seeds=[4], resume=False, candidates=True)
    last = json.loads((folder / "meta.json").read_text())
    assert [c["seed"] for c in last["candidates"]] == [4]
    assert last["return_mean"] == max(best, last["candidates"][0]["return_mean"])

    # a SAC candidate (from scratch: 600 steps, all of them before its first update) against the
    # PPO expert there: kept only if it beats it, and whichever stays acts
    train_all([v], steps=600, seeds=[5], resume=False, candidates=True, algorithm="sac")
    sac = json.loads((folder / "meta.json").read_text())
    assert [(c["seed"], c["steps"]) for c in sac["candidates"]] == [(5, 600)]
    assert sac["algorithm"] == ("sac" if sac["kept"] == "seed 5" else "ppo")
    assert sac["return_mean"] == max(last["return_mean"], sac["candidates"][0]["return_mean"])
    assert ExpertPolicy(folder)(v.make().observation_space.sample()[None]).shape == (1, 3)

    # one seed trained in place (no candidates): kept whatever it returns, every call on record
    train_all([v], steps=2048, seeds=[6], resume=False)
    final = json.loads((folder / "meta.json").read_text())
    assert final["seed"] == 6 and final["kept"] == "seed 6 (trained in place)" and final["steps"] == 2048
    assert [[c["seed"] for c in h["candidates"]] for h in final["history"]] == [[0, 1], [2, 3], [4], [5], [6]]
    assert [(h["algorithm"], h["fresh"]) for h in final["history"]] == [("ppo", False)] * 2 + [
        ("ppo", True),
        ("sac", True),
        ("ppo", True),
    ]
