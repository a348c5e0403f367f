"""The DCC baseline at tiny budgets: its action maps recover the correspondence between the
demonstrators' dynamics and the imitator's (the identity where they are the same, the rotation
where the demonstrator's actions are rotated), the weights decide which demonstrations it
learns from, and it checkpoints and resumes exactly, on the point mass and on a MuJoCo setting."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from pydantic import ValidationError

from algos.config import DccConfig
from algos.dcc import Dcc, Pool
from algos.demonstrations import DemonstrationSet, rollout
from algos.imitation import has_checkpoint
from algos.trial import TrialConfig
from envs import Variant, get_setting
from tests.conftest import Stop

POINTMASS = get_setting("pointmass")
SMALL = DccConfig(
    random_episodes=20,
    branch_width=64,
    joint_width=128,
    policy_hidden=(32, 32),
    steps_per_epoch=500,
    pretrain_epochs=2,
    pretrain_lr=((0, 1e-3),),
    epochs=2,
    eval_episodes=1,
)


def random_demonstrations(variant: Variant, setting: str, episodes: int, seed: int) -> DemonstrationSet:
    """``episodes`` episodes of ``variant`` under uniform random actions, as demonstrations."""
    env = variant.make()
    space = env.action_space
    rng = np.random.default_rng(seed)
    trs = tuple(rollout(env, lambda _: rng.uniform(space.low, space.high), seed + k) for k in range(episodes))
    env.close()
    return DemonstrationSet(setting, variant.name, variant.gym_id, trs, seed)


def _map_error(dcc: Dcc, rotation: float) -> tuple[float, float]:
    """Mean |P(s, a) - R a| over actions a in the disk of radius 0.9 (where R a stays within the
    bounds) at the imitator's states, and the same error of the identity map."""
    rng = np.random.default_rng(7)
    a = rng.uniform(-1, 1, (2000, 2))
    a = a[np.linalg.norm(a, axis=1) < 0.9]
    s = dcc.own["s"][: len(a)]
    c, sn = math.cos(rotation), math.sin(rotation)
    target = a @ np.array([[c, -sn], [sn, c]]).T
    with torch.no_grad():
        mapped = dcc.to_own(s, torch.as_tensor(a[: len(s)], dtype=torch.float32)).numpy()
    return float(np.abs(mapped - target[: len(s)]).mean()), float(np.abs(a - target).mean())


@pytest.mark.parametrize(("demonstrator", "rotation"), [("imitator", 0.0), ("rotated", math.pi / 2)])
def test_the_action_map_recovers_the_correspondence_between_the_dynamics(demonstrator, rotation):
    """Random demonstrations in the demonstrator's dynamics, random trajectories in the imitator's:
    where the dynamics are the same the learned map P sends each action to itself (far closer
    than a constant map), where the demonstrator's actions are rotated by 90 degrees P rotates
    them back (far closer than the identity), with no pairing of the two sides given."""
    variant = POINTMASS.imitator if demonstrator == "imitator" else POINTMASS.demonstrator(demonstrator).variant
    demos = random_demonstrations(variant, POINTMASS.name, 20, seed=0)
    dcc = Dcc(POINTMASS.imitator.make, [demos], [np.ones(len(demos))], SMALL, seed=0)
    dcc.pretrain()
    for _ in range(SMALL.epochs):
        dcc.train_epoch()
    err, identity_err = _map_error(dcc, rotation)
    if rotation == 0.0:
        constant_err = _map_error(dcc, math.pi)[1] / 2  # |a - 0|, half of |a - (-a)|
        assert err < 0.4 * constant_err, (err, constant_err)
    else:
        assert err < 0.25 * identity_err, (err, identity_err)


def test_only_demonstrations_of_positive_weight_are_learned_from(rotated_and_ghost):
    sets = [rotated_and_ghost["rotated"], rotated_and_ghost["ghost"]]
    tiny = SMALL.model_copy(update={"random_episodes": 2})
    only_ghost = Dcc(POINTMASS.imitator.make, sets, [np.zeros(4), np.ones(4)], tiny, seed=0)
    ghost_states = np.concatenate([tr.observations[:-1] for tr in sets[1].trajectories])
    assert np.allclose(only_ghost.demo_s.numpy(), ghost_states.astype(np.float32))
    assert float(only_ghost.cdf[-1]) == pytest.approx(1.0)  # p_w over the kept transitions
    with pytest.raises(ValueError, match="every demonstration has weight 0"):
        Dcc(POINTMASS.imitator.make, sets, [np.zeros(4), np.zeros(4)], tiny, seed=0)


def test_the_pool_passes_a_batch_until_full_then_swaps_about_half():
    gen = torch.Generator().manual_seed(0)
    pool = Pool(4, 1)
    first = torch.arange(4.0)[:, None]
    assert torch.equal(pool.query(first, gen), first) and pool.count == 4
    later = torch.full((1000, 1), 9.0)
    out = pool.query(later, gen)
    swapped = float((out != 9.0).float().mean())
    assert 0.4 < swapped < 0.6  # stored ones handed out (the first ones, or 9s put back)
    assert torch.equal(Pool(0, 1).query(first, gen), first)


def test_without_a_pool_the_maps_train_on_the_current_batch():
    """pool_size 0 (no pool of past samples): the discriminator's step must not free the maps'
    graph, so an epoch trains both and moves the maps."""
    demos = random_demonstrations(POINTMASS.imitator, POINTMASS.name, 5, seed=0)
    config = SMALL.model_copy(
        update={"pool_size": 0, "random_episodes": 5, "steps_per_epoch": 20, "pretrain_epochs": 1}
    )
    dcc = Dcc(POINTMASS.imitator.make, [demos], [np.ones(len(demos))], config, seed=0)
    dcc.pretrain()
    before = [p.detach().clone() for p in dcc.to_own.parameters()]
    dcc.train_epoch()
    assert any(not torch.equal(b, p) for b, p in zip(before, dcc.to_own.parameters(), strict=True))


def test_the_maps_train_against_a_frozen_forward_model_and_act_translates_the_cloned_policy():
    """While the action maps train, the forward model F and the cloned policy pi_d stay as
    pretraining left them (the cycle loss goes through F, the maps alone move), and the imitator
    acts with P(s, pi_d(s)), clipped to its bounds."""
    demos = random_demonstrations(POINTMASS.imitator, POINTMASS.name, 5, seed=0)
    config = SMALL.model_copy(update={"random_episodes": 5, "steps_per_epoch": 20, "pretrain_epochs": 1})
    dcc = Dcc(POINTMASS.imitator.make, [demos], [np.ones(len(demos))], config, seed=0)
    dcc.pretrain()
    frozen = [p.detach().clone() for net in (dcc.forward_model, dcc.policy) for p in net.parameters()]
    dcc.train_epoch()
    after = [p for net in (dcc.forward_model, dcc.policy) for p in net.parameters()]
    assert all(torch.equal(b, p) for b, p in zip(frozen, after, strict=True))
    obs = dcc.own["s"][:8].numpy().astype(np.float64)
    with torch.no_grad():
        s = torch.as_tensor(obs, dtype=torch.float32)
        translated = np.clip(dcc.to_own(s, dcc.policy(s)).double().numpy(), dcc.low, dcc.high)
    assert np.allclose(np.stack([dcc.act(o) for o in obs]), translated, atol=1e-6)
    assert not np.allclose(translated, np.stack([dcc.act_untranslated(o) for o in obs]), atol=1e-3)


def _stop_after(evaluations: int):
    seen = []

    def on_eval(steps, ret, success, training):
        seen.append(steps)
        if len(seen) == evaluations:
            raise Stop

    return on_eval


@pytest.mark.parametrize("setting", ["pointmass", "hopper"])
def test_a_stopped_dcc_resumes_from_its_checkpoint_exactly(setting, tmp_path):
    """Stopped after its first epoch, resumed from the checkpoint: the same curve as a run without
    the stop (the point mass, and Hopper's imitator from one of its demonstrators' random episodes)."""
    s = get_setting(setting)
    d = s.demonstrators[0]
    demos = random_demonstrations(d.variant, s.name, 3, seed=1)
    cfg = SMALL.model_copy(
        update={
            "random_episodes": 3,
            "steps_per_epoch": 50,
            "pretrain_epochs": 2,
            "epochs": 3,
            "map_lr": ((0, 1e-3), (2, 3e-4)),
        }
    )
    ck = tmp_path / "ck"
    first = Dcc(s.imitator.make, [demos], [np.ones(len(demos))], cfg, seed=3, checkpoint_dir=ck)
    with pytest.raises(Stop):
        first.learn(on_eval=_stop_after(2))  # step 0 (untranslated), then the first epoch
    assert has_checkpoint(ck) and first.pretrained and first.epoch == 1
    saved = {k: v.clone() for k, v in first.to_own.state_dict().items()}
    resumed = Dcc(s.imitator.make, [demos], [np.ones(len(demos))], cfg, seed=3, checkpoint_dir=ck)
    assert resumed.pretrained and resumed.epoch == 1
    for k, v in resumed.to_own.state_dict().items():
        assert torch.equal(v, saved[k]), k
    result = resumed.learn()
    uninterrupted = Dcc(s.imitator.make, [demos], [np.ones(len(demos))], cfg, seed=3).learn()
    assert result.curve == uninterrupted.curve and result.disc_loss == uninterrupted.disc_loss
    assert [step for step, _ in result.curve] == [0, 50, 100, 150]  # untranslated, then each epoch


def test_the_dcc_method_is_its_own_stage_2():
    cfg = TrialConfig(setting="pointmass", method="dcc")
    assert cfg.imitation == "dcc" and cfg.stage2 is cfg.dcc
    assert cfg.stage2_steps == cfg.dcc.epochs * cfg.dcc.steps_per_epoch
    assert "dcc" in cfg.sections_in_use() and not {"sail", "gaifo", "fmdp"} & cfg.sections_in_use()
    with pytest.raises(ValidationError, match="method dcc is its own stage 2"):
        TrialConfig(setting="pointmass", method="dcc", imitation="gaifo")
    assert TrialConfig(setting="pointmass", method="ours", imitation="dcc").imitation == "dcc"  # ours' weights in DCC


def test_a_learning_rate_schedule_must_start_at_epoch_0_and_increase():
    for bad in (((1, 1e-3),), ((0, 1e-3), (0, 1e-4)), ((0, 0.0),), ()):
        with pytest.raises(ValidationError):
            DccConfig(map_lr=bad)


def test_demonstration_transitions_are_drawn_from_p_w(rotated_and_ghost):
    """The sampler's frequencies follow p_w: a demonstration of weight 3 is drawn three times as
    often per transition as one of weight 1."""
    ds = rotated_and_ghost["rotated"]
    tiny = SMALL.model_copy(update={"random_episodes": 1, "batch_size": 20_000})
    dcc = Dcc(POINTMASS.imitator.make, [ds], [np.array([3.0, 1.0, 1.0, 1.0])], tiny, seed=0)
    first = len(ds.trajectories[0])
    drawn = dcc._demo_batch()
    share = float((drawn < first).float().mean())
    expected = 3 * first / (3 * first + sum(len(tr) for tr in ds.trajectories[1:]))
    assert share == pytest.approx(expected, abs=0.015)
    assert int(drawn.max()) < len(dcc.demo_s)
