"""The point-mass world: state setting, the wall, and which transitions the imitator can make."""

from __future__ import annotations

import numpy as np
import pytest

from envs import get_setting
from envs.pointmass import STEP_LENGTH, WALL_Y

SETTING = get_setting("pointmass")


def make(name: str):
    if name == "imitator":
        return SETTING.imitator.make()
    return SETTING.demonstrator(name).variant.make()


def test_set_state_puts_the_point_there_and_observation_is_the_state():
    env = make("imitator")
    env.reset(seed=0)
    obs = env.unwrapped.set_state(np.array([0.7, -0.3]))
    assert np.array_equal(obs, [0.7, -0.3])
    assert np.array_equal(env.unwrapped.get_state(), obs)
    with pytest.raises(ValueError):
        env.unwrapped.set_state(np.zeros(3))


def test_wall_blocks_the_imitator_but_not_the_ghost():
    for name, passes in (("imitator", False), ("ghost", True)):
        env = make(name)
        env.reset(seed=0)
        env.unwrapped.set_state(np.array([0.0, WALL_Y - 0.05]))
        obs, *_ = env.step(np.array([0.0, 1.0]))
        assert (obs[1] > WALL_Y) == passes, name


def test_same_dynamics_same_next_state_different_dynamics_differ():
    a = np.array([0.3, -0.8])
    nxt = {}
    for name in ("imitator", "rotated", "weak", "fast", "ghost"):
        env = make(name)
        env.reset(seed=0)
        env.unwrapped.set_state(np.array([0.5, 0.2]))
        nxt[name] = env.step(a)[0]
    twin = make("imitator")
    twin.reset(seed=5)
    twin.unwrapped.set_state(np.array([0.5, 0.2]))
    assert np.array_equal(twin.step(a)[0], nxt["imitator"])
    for name in ("rotated", "weak", "fast"):
        assert not np.allclose(nxt[name], nxt["imitator"]), name
    assert np.allclose(nxt["ghost"], nxt["imitator"])  # away from the wall the ghost is the imitator


@pytest.mark.parametrize("name,feasible", [(d.name, d.feasible) for d in SETTING.demonstrators])
def test_feasible_label_matches_whether_imitator_can_make_each_transition(name, feasible):
    """Replay every demonstration transition in the imitator with the best action it has."""
    from algos.experts import scripted_demonstrations

    d = SETTING.demonstrator(name)
    demos = scripted_demonstrations(d.variant.make(), SETTING.name, name, d.expert["route"], 3, seed=1)
    env = make("imitator")
    env.reset(seed=0)
    worst = 0.0
    for tr in demos.trajectories:
        for s, s_next in zip(tr.states[:-1], tr.states[1:]):
            env.unwrapped.set_state(s)
            action = np.clip((s_next - s) / STEP_LENGTH, -1, 1)  # imitator: no rotation, gain 1
            got = env.step(action)[0]
            worst = max(worst, float(np.linalg.norm(got - s_next)))
    if feasible:
        assert worst < 1e-9
    else:
        assert worst > 0.05
