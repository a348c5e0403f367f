"""MuJoCo experts and the demonstrations built from them (tiny real budgets)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from algos.demonstrations import DemonstrationSet
from algos.experts import ExpertConfig, ExpertPolicy, train_expert
from algos.pipeline import build_demonstrations, load_demonstrations
from envs import get_setting
from envs.physics import set_state

TINY = ExpertConfig(steps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=1, eval_episodes=2)


@pytest.fixture(scope="module")
def hopper_experts(tmp_path_factory):
    root = tmp_path_factory.mktemp("experts")
    setting = get_setting("hopper")
    for d in setting.demonstrators:
        train_expert(d.variant.make, root / d.variant.name, TINY, seed=0)
    return root


def test_expert_files_load_and_training_resumes(hopper_experts):
    folder = hopper_experts / "Hopper-gravity9.8"
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["steps"] == 256 and len(meta["returns"]) == 2
    expert = ExpertPolicy(folder)
    obs = np.zeros((3, 12))
    assert expert(obs).shape == (3, 3)
    assert sum(f.stat().st_size for f in folder.iterdir()) < 200_000  # small enough to commit
    again = train_expert(get_setting("hopper").demonstrators[1].variant.make, folder, TINY, seed=0)
    assert again["steps"] == 512
    assert not list(hopper_experts.glob("*.tmp"))


def test_demos_build_from_experts_stores_states_that_reproduce_observations(hopper_experts, tmp_path):
    setting = get_setting("hopper")
    counts = {d.name: 3 for d in setting.demonstrators}
    paths = build_demonstrations(setting, tmp_path, hopper_experts, counts)
    assert set(paths) == {d.name for d in setting.demonstrators}
    demos = load_demonstrations(setting, tmp_path)
    imitator = setting.imitator.make()
    imitator.reset(seed=0)
    for name, ds in demos.items():
        assert len(ds) == 3 and ds.obs_dim == 12
        tr = ds.trajectories[-1]
        assert tr.states.shape == (len(tr) + 1, 12)
        assert np.allclose(set_state(imitator, tr.states[-1]), tr.observations[-1], atol=1e-12)
        assert ds.gym_id == setting.demonstrator(name).variant.gym_id
    # deterministic: the same experts and seeds give the same demonstrations
    again = build_demonstrations(setting, tmp_path / "again", hopper_experts, counts)
    a = DemonstrationSet.load(paths["gravity2"]).trajectories[0].observations
    b = DemonstrationSet.load(again["gravity2"]).trajectories[0].observations
    assert np.array_equal(a, b)


def test_missing_mujoco_demonstrations_name_the_build_command(tmp_path):
    from algos.demonstrations import DemonstrationError

    with pytest.raises(DemonstrationError, match="harness demos build hopper"):
        load_demonstrations(get_setting("hopper"), tmp_path)


SAC_TINY = ExpertConfig(
    algorithm="sac",
    steps=3_000,
    n_envs=1,
    hidden=(64, 64),
    activation="relu",
    batch_size=64,
    learning_starts=500,
    norm_obs=False,
    norm_reward=False,
    eval_episodes=5,
)


def test_a_sac_expert_is_saved_as_its_actor_and_reloaded_acts_as_trained(tmp_path):
    """3000 SAC steps on InvertedPendulum learn to balance for a while: the expert reloaded from
    its files (the actor alone, the identity for observations) keeps the pole up several times
    longer than an untrained actor does, and it acts in the action bounds."""
    import gymnasium as gym

    from algos.demonstrations import episode_returns
    from algos.experts import load_policy

    make = lambda: gym.make("InvertedPendulum-v5")  # noqa: E731
    folder = tmp_path / "pendulum"
    meta = train_expert(make, folder, SAC_TINY, seed=0, resume=False)
    assert meta["algorithm"] == "sac" and meta["steps"] == 3_000 and meta["recipe"]["learning_starts"] == 500
    assert sum(f.stat().st_size for f in folder.iterdir()) < 100_000
    expert = ExpertPolicy(folder)
    obs = np.random.default_rng(0).normal(size=(4, 4))
    assert np.array_equal(expert.normalise(obs), obs)  # observations were not normalised
    assert np.all(np.abs(expert(obs)) <= 3.0)
    trained = np.mean(episode_returns(make(), expert, 5, seed=123))
    untrained = load_policy(folder / "policy.pt", (64, 64), "sac", "relu")
    for p in untrained.actor.parameters():
        torch.nn.init.normal_(p, std=0.01)
    from algos.rl import deterministic_act

    baseline = np.mean(episode_returns(make(), deterministic_act(untrained), 5, seed=123))
    assert trained > 2.5 * baseline and trained > 50, (trained, baseline)


def test_an_expert_is_continued_only_by_its_own_algorithm_and_never_when_sac(hopper_experts, tmp_path):
    """PPO continues a PPO expert; SAC continues nothing: training is refused before it starts
    and the folder is left as it was."""
    import shutil

    ppo_folder = tmp_path / "ppo"
    shutil.copytree(hopper_experts / "Hopper-gravity9.8", ppo_folder)
    make = get_setting("hopper").demonstrators[1].variant.make
    before = (ppo_folder / "meta.json").read_text()
    with pytest.raises(ValueError, match="was trained with ppo, so sac cannot continue it"):
        train_expert(make, ppo_folder, replace(SAC_TINY, steps=10), seed=0)
    assert (ppo_folder / "meta.json").read_text() == before and not list(tmp_path.glob("*.tmp"))
    sac_folder = tmp_path / "sac"
    train_expert(make, sac_folder, replace(SAC_TINY, steps=600, eval_episodes=1), seed=0, resume=False)
    with pytest.raises(ValueError, match="is a SAC expert, which is trained from scratch only"):
        train_expert(make, sac_folder, replace(SAC_TINY, steps=600), seed=0)
    with pytest.raises(ValueError, match="was trained with sac, so ppo cannot continue it"):
        train_expert(make, sac_folder, TINY, seed=0)
    fresh = train_expert(make, sac_folder, replace(SAC_TINY, steps=600, eval_episodes=1), seed=1, resume=False)
    assert fresh["steps"] == 600 and fresh["seed"] == 1


def test_an_unknown_algorithm_or_activation_is_refused():
    with pytest.raises(ValueError, match="unknown expert algorithm 'td3'"):
        ExpertConfig(algorithm="td3")
    with pytest.raises(ValueError, match="unknown activation 'gelu'"):
        ExpertConfig(activation="gelu")
