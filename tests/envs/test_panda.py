"""The simulated robot arm (envs/panda.py) and the ``panda`` setting: real PyBullet, headless."""

from __future__ import annotations

import numpy as np
import pytest

from envs.panda import GOAL, GOAL_RADIUS, R_GOAL, R_HIT, R_STEP, STEP_LENGTH, PandaEnv


@pytest.fixture(scope="module")
def arms():
    three, seven = PandaEnv(3), PandaEnv(7)
    yield three, seven
    three.close()
    seven.close()


def test_the_three_dof_arm_stays_in_its_plane_under_any_action(arms):
    three, _ = arms
    rng = np.random.default_rng(0)
    obs, _ = three.reset(seed=1)
    locked = obs[3:10][[0, 2, 4, 6]]
    assert np.all(locked[:3] == 0.0)
    for _ in range(300):
        obs, _, terminated, _, _ = three.step(rng.uniform(-1, 1, 2))
        assert abs(obs[1]) < 1e-9  # the end effector's y
        assert np.array_equal(obs[3:10][[0, 2, 4, 6]], locked)  # joints 1, 3, 5, 7 stay locked
        if terminated:
            obs, _ = three.reset(seed=2)


def test_reset_is_deterministic_for_a_seed(arms):
    _, seven = arms
    a, _ = seven.reset(seed=5)
    b, _ = seven.reset(seed=5)
    c, _ = seven.reset(seed=6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def _drive(env, waypoints, steps=2000):
    """Head to each waypoint at full speed; returns (total reward, steps, last info)."""
    obs, _ = env.reset(seed=0)
    k, total = 0, 0.0
    for n in range(1, steps + 1):
        while k < len(waypoints) - 1 and np.linalg.norm(waypoints[k] - obs[:3]) < 0.02:
            k += 1
        delta = waypoints[k] - obs[:3]
        move = delta / max(np.linalg.norm(delta), STEP_LENGTH)
        obs, r, terminated, _, info = env.step(move[[0, 2]] if env.dof == 3 else move)
        total += r
        if terminated:
            return total, n, info
    return total, steps, info


def test_the_goal_and_a_collision_end_the_episode_with_the_papers_reward(arms):
    three, _ = arms
    over = [np.array(p) for p in ((0.56, 0, 0.4), (0.75, 0, 0.35), (0.81, 0, 0.2), tuple(GOAL))]
    total, n, info = _drive(three, over)
    assert info["success"] and not info["hit"]
    assert total == pytest.approx(n * R_STEP + R_GOAL)
    assert np.linalg.norm(three.end_effector() - GOAL) < GOAL_RADIUS
    into_the_box = [np.array([0.56, 0.0, 0.1])]
    total, n, info = _drive(three, into_the_box)
    assert info["hit"] and not info["success"]
    assert total == pytest.approx(n * R_STEP + R_HIT)


def test_set_state_puts_the_arm_back_exactly_and_keeps_the_locked_joints_locked(arms):
    three, seven = arms
    seven.reset(seed=0)
    for a in np.random.default_rng(1).uniform(-1, 1, (40, 3)):
        seven.step(a)
    state, obs = seven.get_state(), seven._obs()
    seven.reset(seed=3)
    assert np.allclose(seven.set_state(state), obs, atol=1e-12)
    locked = three.reset(seed=0)[0][3:10][[0, 2, 4, 6]]
    three.set_state(state)  # the 7-DoF arm's state on the 3-DoF arm: only its own joints move there
    assert np.array_equal(three.get_state()[[0, 2, 4, 6]], locked) and abs(three.end_effector()[1]) < 1e-9


@pytest.mark.parametrize(
    ("action", "message"),
    [(np.zeros(3), r"action has shape \(2,\)"), (np.array([np.nan, 0.0]), "must be finite")],
)
def test_bad_actions_are_refused(arms, action, message):
    three, _ = arms
    three.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        three.step(action)
    with pytest.raises(ValueError, match="dof must be 3 or 7"):
        PandaEnv(5)
