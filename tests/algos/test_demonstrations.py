"""Demonstration files: round trip, validation of corrupt or mismatched files, subsets by seed."""

from __future__ import annotations

import numpy as np
import pytest

from algos.demonstrations import DemonstrationError, DemonstrationSet, Trajectory
from algos.experts import scripted_demonstrations
from envs import get_setting

SETTING = get_setting("pointmass")


def small_set(n: int = 4) -> DemonstrationSet:
    d = SETTING.demonstrator("rotated")
    return scripted_demonstrations(d.variant.make(), SETTING.name, d.name, d.expert["route"], n, seed=3)


def test_round_trip_keeps_every_array(tmp_path):
    ds = small_set()
    path = tmp_path / "rotated.npz"
    ds.save(path)
    back = DemonstrationSet.load(path, expect_setting="pointmass", expect_demonstrator="rotated")
    assert len(back) == len(ds) and back.gym_id == ds.gym_id
    for a, b in zip(ds.trajectories, back.trajectories):
        for name in ("observations", "states", "actions", "rewards"):
            assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not list(tmp_path.glob("*.tmp*"))


def test_missing_corrupt_and_mismatched_files_are_refused(tmp_path):
    with pytest.raises(DemonstrationError, match="does not exist"):
        DemonstrationSet.load(tmp_path / "nope.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file at all")
    with pytest.raises(DemonstrationError, match="corrupt: not a whole .npz archive") as refused:
        DemonstrationSet.load(bad)
    assert "pickle" not in str(refused.value)  # numpy's own message invites an unsafe load
    good = tmp_path / "good.npz"
    small_set().save(good)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    with pytest.raises(DemonstrationError, match="corrupt"):
        DemonstrationSet.load(truncated)
    with pytest.raises(DemonstrationError, match="expected 'ghost'"):
        DemonstrationSet.load(good, expect_demonstrator="ghost")


def test_inconsistent_lengths_are_refused(tmp_path):
    good = tmp_path / "good.npz"
    small_set().save(good)
    with np.load(good) as f:
        data = dict(f)
    data["lengths"] = data["lengths"] + 1
    np.savez(tmp_path / "lying.npz", **data)
    with pytest.raises(DemonstrationError, match="lengths imply"):
        DemonstrationSet.load(tmp_path / "lying.npz")


def test_trajectory_validates_shapes():
    with pytest.raises(DemonstrationError, match="observations"):
        Trajectory(np.zeros((3, 2)), np.zeros((4, 2)), np.zeros((3, 2)), np.zeros(3))
    with pytest.raises(DemonstrationError, match="NaN"):
        Trajectory(np.full((4, 2), np.nan), np.zeros((4, 2)), np.zeros((3, 2)), np.zeros(3))


def test_subset_is_deterministic_by_seed():
    ds = small_set(10)
    a, b, c = ds.subset(0.3, seed=1), ds.subset(0.3, seed=1), ds.subset(0.3, seed=2)
    assert len(a) == 3
    key = lambda s: [t.observations[0].tobytes() for t in s.trajectories]  # noqa: E731
    assert key(a) == key(b)
    assert key(a) != key(c)


def test_the_imitators_own_trajectories_are_made_in_its_dynamics_by_its_planner():
    from algos.experts import imitator_ceiling
    from algos.pipeline import CONTROL, imitator_demonstrations
    from envs.physics import set_state

    setting = get_setting("pointmass")
    ds = imitator_demonstrations(setting, 5)
    assert (ds.demonstrator, len(ds), ds.gym_id) == (CONTROL, 5, setting.imitator.gym_id)
    # the planner with the demonstrators' action noise: close to the imitator's ceiling
    mean = float(np.mean([tr.ret for tr in ds.trajectories]))
    assert mean > 0.8 * imitator_ceiling(setting)
    # every step is one the imitator made: replaying the actions in its env gives the same states
    env = setting.imitator.make()
    tr = ds.trajectories[0]
    env.reset(seed=0)
    set_state(env, tr.states[0])
    for t, a in enumerate(tr.actions):
        obs, *_ = env.step(a)
        assert np.allclose(obs, tr.observations[t + 1])
    env.close()


@pytest.mark.parametrize("name", ["pointmass", "swimmer"])
def test_the_paced_control_is_the_imitators_own_motion_at_twice_its_speed(name):
    from algos.pipeline import PACED, imitator_demonstrations, paced_demonstrations
    from envs.physics import set_state, velocity_dims
    from harness.expert_training import experts_dir

    setting = get_setting(name)
    control = imitator_demonstrations(setting, 2, experts_dir())
    paced = paced_demonstrations(control, setting)
    assert (paced.demonstrator, len(paced), paced.gym_id) == (PACED, 2, control.gym_id)
    env = setting.imitator.make()
    env.reset(seed=0)
    vel = list(velocity_dims(env))
    pos = [i for i in range(control.obs_dim) if i not in vel]
    for tr, fast in zip(control.trajectories, paced.trajectories):
        assert len(fast) == len(tr) // 2
        # where the imitator was at steps 0, 2, 4, ..., reached at steps 0, 1, 2, ..., twice as fast
        assert np.array_equal(fast.observations[:, pos], tr.observations[: 2 * len(fast) + 1 : 2, pos])
        assert np.allclose(fast.observations[:, vel], 2 * tr.observations[: 2 * len(fast) + 1 : 2, vel])
        assert fast.ret == pytest.approx(float(tr.rewards[: 2 * len(fast)].sum()))
        # its states and observations agree: the f-MDP starts from a state it can be put onto
        for k in (0, len(fast) // 2, len(fast)):
            assert np.allclose(set_state(env, fast.states[k]), fast.observations[k])
    env.close()
    assert vel if name == "swimmer" else not vel  # the point mass has no velocity in its state
    with pytest.raises(ValueError, match="pace factor"):
        paced_demonstrations(control, setting, factor=1)


def test_another_draw_holds_other_episodes_of_the_same_experts(tmp_path):
    from algos.pipeline import demonstration_path, load_demonstrations

    setting = get_setting("pointmass")
    first = load_demonstrations(setting, tmp_path)
    second = load_demonstrations(setting, tmp_path, draw=1)  # the point mass builds it itself
    assert demonstration_path(tmp_path, "pointmass", "ghost", 1).name == "ghost.draw1.npz"
    for name in first:
        assert len(first[name]) == len(second[name]) == setting.demonstrator(name).count
        assert first[name].content_hash() != second[name].content_hash()
        starts = {tuple(tr.observations[0]) for tr in first[name].trajectories}
        assert not starts & {tuple(tr.observations[0]) for tr in second[name].trajectories}
    # the same draw again is the same data
    assert load_demonstrations(setting, tmp_path, draw=1)["ghost"].content_hash() == second["ghost"].content_hash()
    with pytest.raises(DemonstrationError, match="--draw 2"):
        load_demonstrations(get_setting("hopper"), tmp_path, draw=2)
