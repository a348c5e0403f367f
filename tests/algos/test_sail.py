"""The SAIL baseline at tiny budgets, on the point mass and on Hopper (its committed gravity15
expert's demonstrations): its models do what the paper says they do (the VAE predicts a held-out
demonstration's next state, the inverse model recovers the imitator's own actions), the weights
decide which demonstration states it aligns with, and it checkpoints and resumes exactly."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from algos.config import SailConfig
from algos.imitation import has_checkpoint
from algos.sail import Sail
from envs import get_setting
from tests.conftest import Stop

SETTING = get_setting("pointmass")
TINY = SailConfig(
    steps=1500,
    batch_steps=300,
    pretrain_epochs=4,
    lr_halving_every=2,
    bc_warmup_epochs=2,
    warmup_steps=300,
    prior_epochs=2,
    freeze_policy_iterations=1,
    eval_every=2,
    eval_episodes=1,
    epochs=2,
    critic_steps=3,
    critic_batch=256,
    inverse_epochs=2,
    policy_hidden=(32, 32),
    value_hidden=(32,),
    critic_hidden=(32, 32),
    vae_latent=8,
    vae_hidden=32,
    inverse_width=32,
    inverse_blocks=2,
)


@pytest.fixture
def demos(rotated_and_ghost):
    return rotated_and_ghost


def _random_transitions(n: int, seed: int) -> dict[str, np.ndarray]:
    env = SETTING.imitator.make()
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    rows = []
    for _ in range(n):
        a = rng.uniform(-1, 1, 2)
        nxt, _, term, trunc, _ = env.step(a)
        rows.append((obs, nxt, a))
        obs = env.reset(seed=int(rng.integers(10_000)))[0] if term or trunc else nxt
    env.close()
    return {k: np.array([r[i] for r in rows]) for i, k in enumerate(("s", "s_next", "a"))}


def test_the_models_predict_the_next_state_and_recover_the_imitators_actions(demos):
    """The VAE predicts a held-out demonstration's next state far better than a constant; the
    inverse model, fitted on the imitator's own transitions, recovers the actions of held-out ones."""
    torch.manual_seed(0)
    train = demos["rotated"].select([0, 1, 2])
    cfg = TINY.model_copy(
        update={"pretrain_epochs": 300, "lr_halving_every": 1000, "warmup_steps": 0, "model_batch": 32}
    )
    sail = Sail(SETTING.imitator.make, [train], [np.ones(3)], cfg, seed=0)
    sail.pretrain()
    held = demos["rotated"].trajectories[3].observations
    s, s_next = sail._tensor(held[:-1]), sail._tensor(held[1:])
    with torch.no_grad():
        vae_err = float(torch.mean((sail.vae.predict(s) - s_next) ** 2))
    constant = float(torch.mean((s_next - sail.exp_next.mean(0)) ** 2))
    assert vae_err < 0.2 * constant, (vae_err, constant)
    fit, test = _random_transitions(1000, 1), _random_transitions(200, 2)
    sail._fit_inverse(
        {"s": sail._tensor(fit["s"]), "s_next": sail._tensor(fit["s_next"]), "a": torch.as_tensor(fit["a"]).float()},
        epochs=80,
        halve=False,
    )
    acts = torch.as_tensor(test["a"]).float()
    with torch.no_grad():
        inv_err = float(torch.mean((sail.inverse(sail._tensor(test["s"]), sail._tensor(test["s_next"])) - acts) ** 2))
    assert inv_err < 0.5 * float(torch.mean((acts - acts.mean(0)) ** 2)), inv_err


def test_the_weights_decide_which_demonstration_states_it_aligns_with(demos):
    sets = [demos["rotated"], demos["ghost"]]
    only_ghost = Sail(SETTING.imitator.make, sets, [np.zeros(4), np.ones(4)], TINY, seed=0)
    ghost = np.concatenate([tr.observations[:-1] for tr in demos["ghost"].trajectories])
    assert len(only_ghost.exp_s) == len(ghost)  # zero-weight states are left out
    assert np.allclose(only_ghost.mean, ghost.mean(0)) and np.allclose(only_ghost.std, ghost.std(0))
    both = Sail(SETTING.imitator.make, sets, [np.ones(4), np.ones(4)], TINY, seed=0)
    assert len(both.exp_s) > len(ghost) and abs(float(both.p.sum()) - 1) < 1e-5
    # the reward is the critic's gap to the expectation under p_w: zero at those very states
    rewards = both.critic_reward(both.exp_s)
    assert abs(float((rewards * both.p).sum())) < 1e-4


def test_the_critic_rewards_the_demonstrations_states_above_the_imitators(demos):
    """Global alignment: after some critic steps against states away from the demonstrations'
    (the imitator's, here the demonstration states shifted), the reward is higher at the
    demonstrations' states than at the imitator's; a critic with its sides swapped fails this."""
    torch.manual_seed(0)
    sail = Sail(
        SETTING.imitator.make, [demos["rotated"]], [np.ones(4)], TINY.model_copy(update={"critic_steps": 200}), seed=0
    )
    fake = sail.exp_s[torch.randperm(len(sail.exp_s))[:256]] + 1.0
    sail._train_critic(fake)
    at_demonstrations, at_imitator = sail.critic_reward(sail.exp_s), sail.critic_reward(fake)
    assert float((at_demonstrations * sail.p).sum()) == pytest.approx(0.0, abs=1e-4)  # measured from E_p
    assert float(at_imitator.mean()) < -0.05, float(at_imitator.mean())


def _stop_after_pretraining():
    """An on_eval that stops the run at its third evaluation: step 0, after pretraining, after the
    first ``eval_every`` iterations."""
    evaluations = []

    def on_eval(steps, ret, success, training):
        evaluations.append(steps)
        if len(evaluations) == 3:
            raise Stop

    return on_eval


def test_a_stopped_sail_resumes_from_its_checkpoint_exactly(demos, tmp_path):
    sets, weights = [demos["rotated"], demos["ghost"]], [np.ones(4), np.ones(4)]
    ck = tmp_path / "ck"
    first = Sail(SETTING.imitator.make, sets, weights, TINY, seed=4, checkpoint_dir=ck)
    with pytest.raises(Stop):
        first.learn(on_eval=_stop_after_pretraining())
    assert has_checkpoint(ck) and first.pretrained
    saved = {k: v.clone() for k, v in first.policy.state_dict().items()}
    resumed = Sail(SETTING.imitator.make, sets, weights, TINY, seed=4, checkpoint_dir=ck)
    assert resumed.pretrained and (resumed.iteration, resumed.steps) == (first.iteration, first.steps)
    for k, v in resumed.policy.state_dict().items():
        assert torch.equal(v, saved[k]), k
    result = resumed.learn()
    uninterrupted = Sail(SETTING.imitator.make, sets, weights, TINY, seed=4).learn()
    assert result.curve == uninterrupted.curve  # the same run as one without the stop
    assert result.curve[-1][0] >= TINY.steps and result.curve[1][0] == TINY.warmup_steps


def test_the_sail_method_is_its_own_stage_2():
    from pydantic import ValidationError

    from algos.trial import TrialConfig

    cfg = TrialConfig(setting="pointmass", method="sail")
    assert cfg.imitation == "sail" and cfg.stage2 is cfg.sail and cfg.stage2_steps == cfg.sail.steps
    with pytest.raises(ValidationError, match="method sail is its own stage 2"):
        TrialConfig(setting="pointmass", method="sail", imitation="gaifo")
    assert (
        TrialConfig(setting="pointmass", method="ours", imitation="sail").imitation == "sail"
    )  # ours' weights in SAIL


@pytest.fixture(scope="module")
def hopper_demos():
    """4 demonstrations of Hopper's gravity15 demonstrator by its committed expert (its feasible
    one), cut to their first 200 steps."""
    from algos.demonstrations import DemonstrationSet, Trajectory
    from algos.experts import ExpertPolicy, expert_demonstrations
    from harness import paths

    s = get_setting("hopper")
    d = s.demonstrator("gravity15")
    full = expert_demonstrations(
        d.variant.make, ExpertPolicy(paths.CHECKOUT / "experts" / d.variant.name), s.name, d.name, 4, seed=0
    )
    cut = tuple(
        Trajectory(tr.observations[:201], tr.states[:201], tr.actions[:200], tr.rewards[:200])
        for tr in full.trajectories
    )
    return DemonstrationSet(full.setting, full.demonstrator, full.gym_id, cut, full.seed)


def test_on_hopper_the_vae_predicts_the_next_state_and_a_stopped_sail_resumes_exactly(hopper_demos, tmp_path):
    """The same checks on a MuJoCo setting: the VAE, trained on 3 of the expert's demonstrations,
    predicts the held-out one's next state far better than a constant; stopped after pretraining
    and resumed from its checkpoint, SAIL gives the curve of a run without the stop."""
    hopper = get_setting("hopper")
    torch.manual_seed(0)
    cfg = TINY.model_copy(
        update={"pretrain_epochs": 200, "lr_halving_every": 1000, "warmup_steps": 0, "model_batch": 64}
    )
    sail = Sail(hopper.imitator.make, [hopper_demos.select([0, 1, 2])], [np.ones(3)], cfg, seed=0)
    sail.pretrain()
    held = hopper_demos.trajectories[3].observations
    s, s_next = sail._tensor(held[:-1]), sail._tensor(held[1:])
    with torch.no_grad():
        vae_err = float(torch.mean((sail.vae.predict(s) - s_next) ** 2))
    constant = float(torch.mean((s_next - sail.exp_next.mean(0)) ** 2))
    assert vae_err < 0.2 * constant, (vae_err, constant)

    sets, weights = [hopper_demos], [np.ones(4)]
    ck = tmp_path / "ck"
    first = Sail(hopper.imitator.make, sets, weights, TINY, seed=4, checkpoint_dir=ck)
    with pytest.raises(Stop):
        first.learn(on_eval=_stop_after_pretraining())
    assert has_checkpoint(ck) and first.pretrained
    resumed = Sail(hopper.imitator.make, sets, weights, TINY, seed=4, checkpoint_dir=ck)
    assert (resumed.iteration, resumed.steps) == (first.iteration, first.steps)
    result = resumed.learn()
    assert result.curve == Sail(hopper.imitator.make, sets, weights, TINY, seed=4).learn().curve
    assert result.curve[-1][0] >= TINY.steps
