"""Nothing the harness loads from storage that a user or another node could have written is
unpickled: a crafted pickle in a GAIfO, goal-VAE, SAIL or DCC checkpoint or in an expert's folder is
refused, and the code inside it never runs."""

from __future__ import annotations

import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from algos.config import GaifoConfig, GoalVaeConfig
from algos.experts import POLICY_FILE, ExpertPolicy, scripted_demonstrations
from algos.gaifo import CHECKPOINT_GENERATOR, ExpertPairs, WeightedGaifo
from algos.goal_vae import WeightedGoalVae
from algos.imitation import CHECKPOINT_STATE, UnreadableCheckpoint, checkpoint_curve, set_aside_unreadable
from envs import get_setting

SETTING = get_setting("pointmass")
EXPERTS = Path(__file__).resolve().parents[2] / "experts"


class _Payload:
    """Unpickling this creates the marker file: the proof that a loader ran stored code."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def _crafted(path: Path, marker: Path) -> None:
    path.write_bytes(pickle.dumps({"curve": _Payload(marker)}))


@pytest.fixture(scope="module")
def pairs():
    d = SETTING.demonstrator("rotated")
    ds = scripted_demonstrations(d.variant.make(), SETTING.name, "rotated", d.expert["route"], 2, seed=0)
    return ds, ExpertPairs.from_demonstrations([ds], [np.ones(2)])


def test_a_crafted_gaifo_checkpoint_is_refused_and_runs_nothing(tmp_path, pairs):
    _, expert = pairs
    cfg = GaifoConfig(steps=400, batch_steps=200, n_envs=2, eval_every=1, eval_episodes=1, generator="ppo")
    ck = tmp_path / "ck"
    WeightedGaifo(SETTING.imitator.make, expert, cfg, seed=0, checkpoint_dir=ck).learn()
    marker = tmp_path / "ran"
    good_state = (ck / CHECKPOINT_STATE).read_bytes()
    _crafted(ck / CHECKPOINT_STATE, marker)
    with pytest.raises(UnreadableCheckpoint, match=CHECKPOINT_STATE):
        WeightedGaifo(SETTING.imitator.make, expert, cfg, seed=0, checkpoint_dir=ck)
    with pytest.raises(UnreadableCheckpoint):
        checkpoint_curve(ck)  # what a resumed trial reads first
    # the generator's archive: a crafted parameter file inside it
    (ck / CHECKPOINT_STATE).write_bytes(good_state)
    archive = ck / CHECKPOINT_GENERATOR
    rebuilt = tmp_path / "rebuilt.zip"
    with zipfile.ZipFile(archive) as src, zipfile.ZipFile(rebuilt, "w") as dst:
        for item in src.infolist():
            data = pickle.dumps(_Payload(marker)) if item.filename == "policy.pth" else src.read(item)
            dst.writestr(item, data)
    shutil.move(rebuilt, archive)
    with pytest.raises(pickle.UnpicklingError):
        WeightedGaifo(SETTING.imitator.make, expert, cfg, seed=0, checkpoint_dir=ck)
    assert not marker.exists()


def test_a_crafted_goal_vae_checkpoint_is_refused(tmp_path, pairs):
    ds, _ = pairs
    cfg = GoalVaeConfig(horizon=3, pairs_per_demonstration=20, iterations=1, eval_every=1, eval_episodes=1, latent=4)
    ck = tmp_path / "ck"
    WeightedGoalVae(SETTING.imitator.make, [ds], [np.ones(2)], cfg, seed=0, checkpoint_dir=ck).learn()
    marker = tmp_path / "ran"
    _crafted(ck / CHECKPOINT_STATE, marker)
    with pytest.raises(UnreadableCheckpoint):
        WeightedGoalVae(SETTING.imitator.make, [ds], [np.ones(2)], cfg, seed=0, checkpoint_dir=ck)
    assert not marker.exists()


def test_a_crafted_dcc_checkpoint_is_refused(tmp_path, pairs):
    from algos.config import DccConfig
    from algos.dcc import Dcc

    ds, _ = pairs
    cfg = DccConfig(random_episodes=1, steps_per_epoch=2, pretrain_epochs=1, epochs=1, eval_episodes=1)
    ck = tmp_path / "ck"
    Dcc(SETTING.imitator.make, [ds], [np.ones(2)], cfg, seed=0, checkpoint_dir=ck).learn()
    marker = tmp_path / "ran"
    _crafted(ck / CHECKPOINT_STATE, marker)
    with pytest.raises(UnreadableCheckpoint):
        Dcc(SETTING.imitator.make, [ds], [np.ones(2)], cfg, seed=0, checkpoint_dir=ck)
    assert not marker.exists()


@pytest.mark.parametrize("content", ["crafted", "numpy", "truncated"])
def test_an_unreadable_checkpoint_is_set_aside_and_the_learner_starts_afresh(tmp_path, pairs, content):
    """What a resumed trial does with a checkpoint it cannot read (crafted; an older version's,
    whose curve held numpy objects; cut short by a full disk): set it aside, start over."""
    ds, _ = pairs
    cfg = GoalVaeConfig(horizon=3, pairs_per_demonstration=20, iterations=1, eval_every=1, eval_episodes=1, latent=4)
    ck = tmp_path / "ck"
    first = WeightedGoalVae(SETTING.imitator.make, [ds], [np.ones(2)], cfg, seed=0, checkpoint_dir=ck).learn()
    assert set_aside_unreadable(ck) is None and checkpoint_curve(ck)  # a readable one stays
    marker = tmp_path / "ran"
    state = ck / CHECKPOINT_STATE
    if content == "crafted":
        _crafted(state, marker)
    elif content == "numpy":
        state.write_bytes(pickle.dumps({"curve": [(np.int64(1), np.float64(2.0))]}))
    else:
        state.write_bytes(state.read_bytes()[:100])
    reason = set_aside_unreadable(ck)
    assert reason is not None and CHECKPOINT_STATE in reason and "\n" not in reason
    assert not ck.exists() and (ck.with_name("ck.unreadable") / CHECKPOINT_STATE).exists()
    again = WeightedGoalVae(SETTING.imitator.make, [ds], [np.ones(2)], cfg, seed=0, checkpoint_dir=ck).learn()
    assert again.curve == first.curve  # started over from nothing, as the first run did
    assert not marker.exists()


def test_a_crafted_expert_policy_is_refused(tmp_path):
    committed = EXPERTS / "Hopper-gravity12"
    folder = tmp_path / "expert"
    shutil.copytree(committed, folder)
    expert = ExpertPolicy(folder)
    assert expert(np.zeros(len(expert.mean))).shape == (3,)  # the committed one loads
    marker = tmp_path / "ran"
    _crafted(folder / POLICY_FILE, marker)
    with pytest.raises(pickle.UnpicklingError):
        ExpertPolicy(folder)
    assert not marker.exists()
