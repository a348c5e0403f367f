"""The goal VAE (stage 2 of the paper's robot experiment) on the point mass: its pairs follow p_w,
it predicts the future position better than a constant, the weights decide which route the
imitator drives, and it checkpoints and resumes exactly."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from algos.config import GoalVaeConfig
from algos.goal_vae import WeightedGoalVae, goal_pairs
from algos.imitation import has_checkpoint
from envs import get_setting
from tests.conftest import Stop

SETTING = get_setting("pointmass")
TINY = GoalVaeConfig(horizon=5, pairs_per_demonstration=100, iterations=6, eval_every=2, eval_episodes=2, latent=16)


@pytest.fixture
def demos(rotated_and_ghost):
    return rotated_and_ghost


def positions_of(ds):
    return [tr.observations[:, :2] for tr in ds.trajectories]


def test_pairs_start_where_p_w_puts_them_and_end_horizon_steps_later():
    a = np.arange(10, dtype=np.float64)[:, None] * np.ones((1, 2))  # positions 0..9
    b = 100 + np.arange(4, dtype=np.float64)[:, None] * np.ones((1, 2))
    s, target = goal_pairs([a, b], np.array([0.0, 1.0]), horizon=3, count=500, rng=np.random.default_rng(0))
    assert np.all(s >= 100)  # only the weighted trajectory
    assert np.array_equal(target[:, 0], np.minimum(s[:, 0] + 3, 103))  # the end, or the last position
    assert set(s[:, 0]) == {100.0, 101.0, 102.0, 103.0}  # every position can start a pair
    s, _ = goal_pairs([a, b], np.array([1.0, 1.0]), horizon=3, count=20_000, rng=np.random.default_rng(1))
    # a trajectory's weight is spread over its positions: 10 of 14 positions are a's
    assert abs(np.mean(s[:, 0] < 100) - 10 / 14) < 0.02
    with pytest.raises(ValueError, match="weight 0"):
        goal_pairs([a, b], np.zeros(2), 3, 10, np.random.default_rng(0))


def test_the_vae_predicts_a_held_out_demonstrations_future_better_than_a_constant(demos):
    ds = demos["rotated"]
    train = {"rotated": ds.select([0, 1, 2])}
    cfg = TINY.model_copy(update={"iterations": 30, "pairs_per_demonstration": 1000})
    vae = WeightedGoalVae(SETTING.imitator.make, list(train.values()), [np.ones(3)], cfg, seed=0)
    held = positions_of(ds)[3]
    s, target = held[:-5], held[5:]
    before = vae.prediction_error(s, target)
    for _ in range(cfg.iterations):
        vae.train_iteration()
    constant = float(np.mean(np.abs(target - vae.target.numpy().mean(axis=0))))
    after = vae.prediction_error(s, target)
    assert after < 0.5 * constant and after < before, (after, constant, before)


def test_the_weights_decide_which_demonstrators_route_the_imitator_drives(demos):
    """One-hot on the feasible rotated demonstrator against one-hot on the ghost (whose straight
    route runs into the pocket's wall for the imitator): the imitator's return follows the weights."""
    cfg = TINY.model_copy(update={"iterations": 20, "eval_every": 20, "pairs_per_demonstration": 1000})
    sets = [demos["rotated"], demos["ghost"]]
    on_rotated = WeightedGoalVae(SETTING.imitator.make, sets, [np.ones(4), np.zeros(4)], cfg, seed=0).learn()
    on_ghost = WeightedGoalVae(SETTING.imitator.make, sets, [np.zeros(4), np.ones(4)], cfg, seed=0).learn()
    assert on_rotated.final_return > on_ghost.final_return + 1.0, (on_rotated.curve, on_ghost.curve)
    assert on_rotated.success == [] and on_rotated.final_success is None  # the point mass defines no success


def test_a_stopped_vae_resumes_from_its_checkpoint_exactly(demos, tmp_path):
    sets, weights = [demos["rotated"], demos["ghost"]], [np.ones(4), np.ones(4)]
    ck = tmp_path / "ck"

    def stop_at_2(steps, ret, success, training):
        if steps == 2:
            raise Stop

    first = WeightedGoalVae(SETTING.imitator.make, sets, weights, TINY, seed=3, checkpoint_dir=ck)
    with pytest.raises(Stop):
        first.learn(on_eval=stop_at_2)
    assert has_checkpoint(ck)
    saved = {k: v.clone() for k, v in first.net.state_dict().items()}
    resumed = WeightedGoalVae(SETTING.imitator.make, sets, weights, TINY, seed=3, checkpoint_dir=ck)
    assert resumed.iteration == 2 and resumed.result.curve == first.result.curve
    for k, v in resumed.net.state_dict().items():
        assert torch.equal(v, saved[k]), k
    seen = []
    result = resumed.learn(on_eval=lambda steps, ret, success, training: seen.append(steps))
    assert seen == [4, 6]  # continues at the next evaluation
    uninterrupted = WeightedGoalVae(SETTING.imitator.make, sets, weights, TINY, seed=3).learn()
    assert result.curve == uninterrupted.curve  # the same run as one without the stop


def test_goal_vae_is_refused_where_the_imitator_has_no_controlled_point():
    from pydantic import ValidationError

    from algos.trial import TrialConfig

    with pytest.raises(ValidationError, match="goal_vae steers a controlled point.*pointmass, panda"):
        TrialConfig(setting="hopper", imitation="goal_vae")
    assert TrialConfig(setting="pointmass", imitation="goal_vae").stage2_steps == 200  # its iterations
    assert TrialConfig(setting="pointmass").stage2_steps == 1_000_000  # GAIfO's environment steps
