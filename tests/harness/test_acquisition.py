"""Acquiring demonstrations under a budget (appendix D.2): the split, the sets, a real estimate."""

from __future__ import annotations

import numpy as np
import pytest

from algos.config import AcquisitionConfig
from algos.pipeline import load_demonstrations
from envs import get_setting
from harness import paths
from harness.acquisition import acquire, allocate
from harness.config import make_trial_config
from harness.errors import UsageError
from harness.stage1 import ray_scorer
from harness.trial import _feasibility_estimate


def test_allocate_is_proportional_capped_and_spends_exactly_the_budget():
    big = dict.fromkeys("abcd", 100)
    assert allocate(10, {"a": 3, "b": 1, "c": 1, "d": 0}, big) == {"a": 6, "b": 2, "c": 2, "d": 0}
    # a full demonstrator's share goes to the others, in proportion
    assert allocate(10, {"a": 3, "b": 1, "c": 1, "d": 0}, {**big, "a": 2}) == {"a": 2, "b": 4, "c": 4, "d": 0}
    assert allocate(7, dict.fromkeys("abcd", 0.0), big) == {"a": 2, "b": 2, "c": 2, "d": 1}  # no signal: even
    assert allocate(50, {"a": 1, "b": 1}, {"a": 3, "b": 4}) == {"a": 3, "b": 4}  # more budget than there is
    rng = np.random.default_rng(0)
    for _ in range(200):
        scores = dict(zip("abcd", rng.random(4) * (rng.random(4) > 0.3)))
        cap = dict(zip("abcd", rng.integers(0, 20, 4).tolist()))
        budget = int(rng.integers(0, 60))
        out = allocate(budget, scores, cap)
        assert sum(out.values()) == min(budget, sum(cap.values()))
        assert all(0 <= out[n] <= cap[n] for n in out)


def test_acquired_sets_hold_the_initial_ones_and_grow_with_the_budget(harness_home):
    full = load_demonstrations(get_setting("pointmass"), paths.data_dir())
    small, rec = acquire(full, AcquisitionConfig(initial=2, budget=8, mode="uniform"), 3, None)
    large, _ = acquire(full, AcquisitionConfig(initial=2, budget=40, mode="uniform"), 3, None)
    assert rec["acquired_extra"] == {"rotated": 2, "weak": 2, "fast": 2, "ghost": 2}
    assert rec["acquired_total"] == {n: len(ds) for n, ds in small.items()} == dict.fromkeys(small, 4)
    for n in full:  # every acquired trajectory is one of the demonstrator's, the small set inside the large
        obs = {ds.observations.tobytes() for ds in large[n].trajectories}
        assert {t.observations.tobytes() for t in small[n].trajectories} <= obs
        assert obs <= {t.observations.tobytes() for t in full[n].trajectories}
    again, _ = acquire(full, AcquisitionConfig(initial=2, budget=8, mode="uniform"), 3, None)
    assert all(
        [t.observations.tobytes() for t in again[n].trajectories]
        == [t.observations.tobytes() for t in small[n].trajectories]
        for n in full
    )


@pytest.mark.expensive(minutes=0.9)
def test_feasibility_spends_the_budget_on_the_feasible_demonstrators(ray_local, harness_home):
    """Ours' estimate from 2 demonstrations each (30k f-MDP steps, the pointmass default) must
    send most of the budget to rotated and weak, whose dynamics the imitator can reproduce."""
    cfg = make_trial_config({"setting": "pointmass", "acquisition": {"initial": 2, "budget": 16}})
    full = load_demonstrations(get_setting("pointmass"), paths.data_dir())
    estimate = _feasibility_estimate(cfg, ray_scorer())
    _, rec = acquire(full, cfg.acquisition, cfg.seed, estimate)
    est, extra = rec["estimate"], rec["acquired_extra"]
    assert min(est["rotated"], est["weak"]) > max(est["fast"], est["ghost"]), est
    assert extra["rotated"] + extra["weak"] > extra["fast"] + extra["ghost"], (est, extra)
    assert sum(extra.values()) == 16


def test_acquisition_refuses_a_demonstration_percentage():
    with pytest.raises(UsageError, match="leave demo_percentage at 100"):
        make_trial_config({"setting": "pointmass", "demo_percentage": 50, "acquisition": {"budget": 4}})
    with pytest.raises(UsageError, match="acquisition.mode"):
        make_trial_config({"setting": "pointmass", "acquisition": {"mode": "greedy"}})
