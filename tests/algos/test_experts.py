"""MuJoCo experts and the demonstrations built from them (tiny real budgets)."""

from __future__ import annotations

import json

import numpy as np
import pytest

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
