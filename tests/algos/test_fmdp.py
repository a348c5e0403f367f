"""The f-MDP wrapper and scoring, checked against what they must do on the point-mass world."""

from __future__ import annotations

import numpy as np
import pytest

from algos.config import FmdpConfig
from algos.experts import scripted_demonstrations
from algos.fmdp import FeasibilityMDP, score_demonstrations
from envs import get_setting
from envs.pointmass import STEP_LENGTH

SETTING = get_setting("pointmass")


def demos_of(name: str, n: int = 3):
    d = SETTING.demonstrator(name)
    return scripted_demonstrations(d.variant.make(), SETTING.name, name, d.expert["route"], n, seed=7)


class ReplayPolicy:
    """The imitator's best action towards the demonstration's next state (its feasible replay).

    Reads the current demonstration from each f-MDP env, so it works batched like an SB3 model.
    """

    def __init__(self, envs):
        self.envs = envs

    def predict(self, obs, deterministic=True):
        actions = []
        for env, o in zip(self.envs, obs):
            target = env._demo.observations[min(env._t + 1, len(env._demo))]
            actions.append(np.clip((target - o[:2]) / STEP_LENGTH, -1, 1))
        return np.array(actions), None


@pytest.mark.parametrize("conditioning,width", [("initial", 4), ("next", 4), ("time", 3)])
def test_reset_puts_the_imitator_on_the_demonstrations_first_state(conditioning, width):
    demos = demos_of("weak")
    env = FeasibilityMDP(SETTING.imitator.make, demos, FmdpConfig(conditioning=conditioning))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (width,)
    starts = [tr.observations[0] for tr in demos.trajectories]
    assert any(np.array_equal(obs[:2], s) for s in starts)
    if conditioning == "initial":
        assert np.array_equal(obs[2:], obs[:2])


def test_episode_lasts_the_demonstration_and_rewards_are_minus_distance():
    demos = demos_of("ghost", 1)
    cfg = FmdpConfig(prediscount=False)
    env = FeasibilityMDP(SETTING.imitator.make, demos, cfg)
    env.reset(seed=0)
    steps, total = 0, 0.0
    done = False
    while not done:
        _, r, terminated, truncated, _ = env.step(np.array([0.0, 0.0]))
        assert r <= 0 and not terminated
        total += r
        steps += 1
        done = truncated
    assert steps == len(demos.trajectories[0])
    demo = demos.trajectories[0].observations
    assert total == pytest.approx(-np.linalg.norm(demo[1:] - demo[0], axis=1).sum())


def test_prediscount_scales_step_t_by_gamma_to_the_t():
    demos = demos_of("rotated", 1)
    plain = FeasibilityMDP(SETTING.imitator.make, demos, FmdpConfig(prediscount=False, gamma_f=0.5))
    disc = FeasibilityMDP(SETTING.imitator.make, demos, FmdpConfig(prediscount=True, gamma_f=0.5))
    plain.reset(seed=0)
    disc.reset(seed=0)
    for t in range(4):
        rp = plain.step(np.zeros(2))[1]
        rd = disc.step(np.zeros(2))[1]
        assert rd == pytest.approx(rp * 0.5**t)


def test_feasible_demonstrations_score_zero_under_replay_infeasible_do_not(monkeypatch):
    """D = 0 exactly when the imitator can follow the demonstration; > 0 when it cannot."""
    import algos.fmdp as fmdp

    made = []
    original = fmdp.FeasibilityMDP

    class Recording(original):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            made.append(self)

    monkeypatch.setattr(fmdp, "FeasibilityMDP", Recording)
    cfg = FmdpConfig(gamma_f=0.99)
    scores = {}
    for name in ("rotated", "weak", "fast", "ghost"):
        demos = demos_of(name)
        made.clear()
        policy = _LazyReplay(made)
        scores[name] = score_demonstrations(policy, SETTING.imitator.make, demos, cfg)
    assert np.allclose(scores["rotated"], 0.0, atol=1e-9)
    assert np.allclose(scores["weak"], 0.0, atol=1e-9)
    assert np.all(scores["fast"] > 1.0)
    assert np.all(scores["ghost"] > 1.0)


class _LazyReplay:
    def __init__(self, made):
        self.made = made

    def predict(self, obs, deterministic=True):
        return ReplayPolicy(self.made).predict(obs, deterministic)
