"""Weighted GAIfO parts: the reward wrapper's pairs, expert resampling from p_w, learning signal."""

from __future__ import annotations

import json
import tempfile

import gymnasium as gym
import numpy as np
import pytest
import torch

from algos.config import GaifoConfig
from algos.experts import scripted_demonstrations
from algos.gaifo import Discriminator, DiscriminatorReplayBuffer, ExpertPairs, WeightedGaifo
from algos.imitation import has_checkpoint
from envs import get_setting
from tests.conftest import benchmark_module

SETTING = get_setting("pointmass")


def sets():
    out = []
    for name in ("rotated", "ghost"):
        d = SETTING.demonstrator(name)
        out.append(scripted_demonstrations(d.variant.make(), SETTING.name, name, d.expert["route"], 2, seed=0))
    return out


def test_expert_pairs_are_consecutive_states_with_p_w():
    s = sets()
    pairs = ExpertPairs.from_demonstrations(s, [np.array([1.0, 1.0]), np.array([0.0, 0.0])])
    first = s[0].trajectories[0]
    assert np.array_equal(pairs.s[0], first.observations[0])
    assert np.array_equal(pairs.s_next[0], first.observations[1])
    assert abs(pairs.p.sum() - 1) < 1e-12
    n_rot = sum(len(t) for t in s[0].trajectories)
    assert np.all(pairs.p[n_rot:] == 0)


def test_resampling_draws_only_weighted_pairs_and_wrapper_records_true_pairs():
    s = sets()
    pairs = ExpertPairs.from_demonstrations(s, [np.array([1.0, 1.0]), np.array([0.0, 0.0])])
    cfg = GaifoConfig(steps=64, batch_steps=32, n_envs=2, eval_episodes=1, generator="ppo")
    g = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=0)
    es, _, _ = g.expert_batch(500)
    rot = np.concatenate([t.observations[:-1] for t in s[0].trajectories])
    assert all(any(np.array_equal(x, r) for r in rot) for x in es[:50])
    # pairs the wrapper records are (s_t, s_{t+1}) of the imitator: one step length apart at most
    g.venv.reset()
    for _ in range(60):  # crosses an episode end (horizon 50): terminal_observation is used
        g.venv.step(np.ones((2, 2), dtype=np.float32))
    ps, pn = g.venv.take_pairs()
    assert ps.shape == pn.shape == (120, 2)
    assert np.all(np.linalg.norm(pn - ps, axis=1) <= 0.1 * np.sqrt(2) + 1e-9)


def test_discriminator_update_separates_policy_from_expert_pairs():
    torch.manual_seed(0)
    s = sets()
    pairs = ExpertPairs.from_demonstrations(s, [np.ones(2), np.ones(2)])
    cfg = GaifoConfig(steps=64, batch_steps=32, n_envs=1, disc_updates=200, disc_lr=1e-2, generator="ppo")
    g = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=0)
    g.venv.reset()
    for _ in range(40):
        g.venv.step(np.array([[0.0, -1.0]], dtype=np.float32))  # walks away from the goal
    ps, pn = g.venv.take_pairs()
    g.venv.pairs_s, g.venv.pairs_next = [ps], [pn]
    g.update_discriminator()
    d: Discriminator = g.discriminator
    assert d.reward(pairs.s, pairs.s_next).mean() > 2 * d.reward(ps, pn).mean()
    # its diagnostics (the last of the 200 steps, before that step's update) say so
    diag = g.training_diagnostics()
    assert diag["disc_accuracy"] > 0.95, diag
    assert diag["disc_p_generator_on_generator"] > 0.9 > 0.1 > diag["disc_p_generator_on_expert"], diag
    assert diag["reward_expert"] > diag["reward_generator"] > 0, diag  # the gail form is -log(1 - P(expert))
    assert g.training_diagnostics() == {}  # each call gives the iterations since the previous one


def test_each_evaluation_gets_the_discriminators_means_since_the_previous_one():
    s = sets()
    pairs = ExpertPairs.from_demonstrations(s, [np.ones(2), np.ones(2)])
    cfg = GaifoConfig(steps=800, batch_steps=200, n_envs=2, eval_every=2, eval_episodes=1, reward="airl")
    g = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=0)
    seen = []
    g.learn(on_eval=lambda steps, ret, success, training: seen.append((steps, dict(training))))
    assert [steps for steps, _ in seen] == [0, 400, 800]
    assert seen[0][1] == {}  # nothing trained before the first evaluation
    for k, (_, diag) in enumerate(seen[1:]):
        assert set(diag) == {
            "disc_loss",
            "disc_p_generator_on_generator",
            "disc_p_generator_on_expert",
            "disc_accuracy",
            "reward_generator",
            "reward_expert",
        }
        assert diag["disc_loss"] == pytest.approx(np.mean(g.result.disc_loss[2 * k : 2 * k + 2]))
        assert 0 <= diag["disc_accuracy"] <= 1
        assert 0 < diag["disc_p_generator_on_generator"] < 1 and 0 < diag["disc_p_generator_on_expert"] < 1
        assert np.isfinite(diag["reward_generator"]) and np.isfinite(diag["reward_expert"])
    assert g.result.training == [(steps, diag) for steps, diag in seen[1:]]  # the history the trial records


def test_latest_pairs_are_the_newest_steps_of_every_environment_in_order():
    space = gym.spaces.Box(-np.inf, np.inf, (2,))
    buf = DiscriminatorReplayBuffer(10, space, gym.spaces.Box(-1, 1, (1,)), n_envs=2)  # 5 steps of 2
    assert buf.latest_pairs(3)[0].shape == (0, 2)  # empty: none
    for t in range(7):  # wraps around: steps 2..6 are held
        obs = np.array([[t, 0.0], [t, 1.0]])
        buf.add(obs, obs + 0.5, np.zeros((2, 1)), np.zeros(2), np.zeros(2), [{}, {}])
    s, s_next = buf.latest_pairs(3)
    assert s.tolist() == [[4, 0], [4, 1], [5, 0], [5, 1], [6, 0], [6, 1]] and np.array_equal(s_next, s + 0.5)
    assert [x[0] for x in buf.latest_pairs(10)[0][::2]] == [2, 3, 4, 5, 6]  # at most what it holds


def _held_steps(buf: DiscriminatorReplayBuffer) -> list[float]:
    """The steps (first coordinate of env 0's s) a buffer holds, oldest first."""
    return [float(x[0]) for x in buf.latest_pairs(buf.buffer_size)[0][:: buf.n_envs]]


@pytest.mark.parametrize("capacity", [5, 10, 3])  # the saved one, a larger one (extends), a smaller one
def test_a_loaded_buffer_holds_the_saved_steps_in_order_whatever_its_capacity(tmp_path, capacity):
    space, act = gym.spaces.Box(-np.inf, np.inf, (2,)), gym.spaces.Box(-1, 1, (1,))
    saved = DiscriminatorReplayBuffer(10, space, act, n_envs=2)  # 5 steps of 2
    for t in range(1, 8):  # wraps around: steps 3..7 are held, the oldest at pos
        obs = np.array([[t, 0.0], [t, 1.0]])
        saved.add(obs, obs + 0.5, np.zeros((2, 1)), np.zeros(2), np.zeros(2), [{}, {}])
    saved.save_arrays(tmp_path / "replay.npz")
    buf = DiscriminatorReplayBuffer(2 * capacity, space, act, n_envs=2)
    buf.load_arrays(tmp_path / "replay.npz")
    held = [3.0, 4.0, 5.0, 6.0, 7.0][-capacity:]
    assert _held_steps(buf) == held
    assert buf.full == (capacity <= 5) and buf.pos == (saved.pos if capacity == 5 else len(held) % capacity)
    s, s_next = buf.sample_pairs(500, np.random.default_rng(0))
    assert set(s[:, 0]) == set(held) and np.array_equal(s_next, s + 0.5)  # never an unwritten row
    obs = np.array([[8.0, 0.0], [8.0, 1.0]])
    buf.add(obs, obs + 0.5, np.zeros((2, 1)), np.zeros(2), np.zeros(2), [{}, {}])
    assert _held_steps(buf) == (held + [8.0])[-capacity:]  # the next step goes after the newest


def test_off_policy_diagnostics_also_score_each_iterations_own_pairs():
    """SAC's discriminator steps sample the whole buffer; the diagnostics add the current policy's
    own pairs of each iteration, and only off-policy."""
    for backbone in ("sac", "paper"):
        cfg = tiny(backbone, eval_every=3)
        g = WeightedGaifo(SETTING.imitator.make, pairs_of([np.ones(2), np.ones(2)], cfg.absorbing), cfg, seed=0)
        seen = []
        g.learn(on_eval=lambda steps, ret, success, training, seen=seen: seen.append(dict(training)))
        recent = {"disc_p_generator_on_recent", "reward_recent"}
        assert recent <= set(seen[-1]) if backbone == "sac" else not recent & set(seen[-1]), (backbone, seen)
        if backbone == "sac":
            assert 0 < seen[-1]["disc_p_generator_on_recent"] < 1 and np.isfinite(seen[-1]["reward_recent"])


class _Stop(Exception):
    pass


def test_a_stopped_run_continues_from_its_checkpoint(tmp_path, monkeypatch):
    """Killed after its first checkpoint, a new trainer on the same folder resumes: same generator,
    discriminator and curve as saved, no re-evaluation at step 0, and it ends at the full budget.
    Neither the new nor the loaded generator leaves an SB3 log folder in the temporary directory."""
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    s = sets()
    pairs = ExpertPairs.from_demonstrations(s, [np.array([1.0, 1.0]), np.array([1.0, 1.0])])
    cfg = GaifoConfig(steps=1200, batch_steps=200, n_envs=2, eval_every=2, eval_episodes=1)
    ck = tmp_path / "ckpt"

    def stop_after_first_checkpoint(steps, ret, success, training):
        if steps > 0:
            raise _Stop

    first = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=3, checkpoint_dir=ck)
    try:
        first.learn(on_eval=stop_after_first_checkpoint)
    except _Stop:
        pass
    else:
        raise AssertionError("the run was not stopped")
    assert first.model.num_timesteps == 400
    saved_curve = list(first.result.curve)
    saved_policy = {k: v.clone() for k, v in first.model.policy.state_dict().items()}
    saved_disc = {k: v.clone() for k, v in first.discriminator.state_dict().items()}
    assert sorted(p.name for p in ck.iterdir()) == ["discriminator.pt", "generator.zip"]

    resumed = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=3, checkpoint_dir=ck)
    assert resumed.model.num_timesteps == 400 and resumed.iteration == 2
    assert resumed.result.curve == saved_curve
    for k, v in resumed.model.policy.state_dict().items():
        assert torch.equal(v, saved_policy[k])
    for k, v in resumed.discriminator.state_dict().items():
        assert torch.equal(v, saved_disc[k])
    seen = []
    result = resumed.learn(on_eval=lambda steps, ret, success, training: seen.append(steps))
    assert seen and seen[0] == 800  # continues: the next evaluation, not step 0 again
    assert result.curve[: len(saved_curve)] == saved_curve
    assert result.curve[-1][0] == resumed.model.num_timesteps == 1200
    assert list(scratch.iterdir()) == []


def test_a_kill_between_the_checkpoint_renames_resumes_from_the_previous_one(tmp_path):
    """``save`` moves the last checkpoint aside before renaming the new one in; a kill between
    the two renames leaves only the previous one (``.old``), and a new trainer continues from it."""
    s = sets()
    pairs = ExpertPairs.from_demonstrations(s, [np.array([1.0, 1.0]), np.array([1.0, 1.0])])
    cfg = GaifoConfig(steps=800, batch_steps=200, n_envs=2, eval_every=1, eval_episodes=1)
    ck = tmp_path / "ckpt"
    first = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=3, checkpoint_dir=ck)

    def stop_at_400(steps, ret, success, training):
        if steps == 400:
            raise _Stop

    with pytest.raises(_Stop):
        first.learn(on_eval=stop_at_400)
    assert has_checkpoint(ck)
    ck.rename(tmp_path / "ckpt.old")  # as if killed after save's first rename
    assert has_checkpoint(ck) and not has_checkpoint(tmp_path / "elsewhere")
    resumed = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=3, checkpoint_dir=ck)
    assert resumed.model.num_timesteps == 400 and [c[0] for c in resumed.result.curve] == [0, 200, 400]
    assert ck.exists() and not (tmp_path / "ckpt.old").exists()
    assert resumed.learn().curve[-1][0] == 800


# --- backbones ------------------------------------------------------------------------------------

TINY = {"steps": 600, "batch_steps": 200, "n_envs": 2, "eval_every": 1, "eval_episodes": 1}
"""A budget that runs three iterations of any backbone in a second or two."""


def tiny(backbone: str, **over) -> GaifoConfig:
    extra = {"sac": {"learning_starts": 50}, "hidden": (32, 32)} if backbone == "sac" else {}
    return GaifoConfig(backbone=backbone, **{**TINY, **extra, **over})


def pairs_of(weights, absorbing: bool = False):
    horizon = SETTING.horizon if absorbing else None
    return ExpertPairs.from_demonstrations(sets(), weights, horizon)


@pytest.mark.parametrize("gradient_steps", [1, -1])
def test_sac_takes_the_gradient_steps_its_options_name(gradient_steps):
    """SAC trains after each step of its vectorised environment: by default one gradient step per
    ``n_envs`` environment steps, with -1 one per environment step, once the random steps are
    done."""
    cfg = tiny("sac", n_envs=4, steps=800, sac={"learning_starts": 100, "gradient_steps": gradient_steps})
    g = WeightedGaifo(SETTING.imitator.make, pairs_of([np.ones(2), np.ones(2)], absorbing=cfg.absorbing), cfg, seed=0)
    g.learn()
    learning = g.model.num_timesteps - g.model.learning_starts  # at most a tenth of the budget
    per_update = cfg.n_envs if gradient_steps == 1 else 1
    assert abs(g.model._n_updates * per_update - learning) <= cfg.n_envs, (g.model._n_updates, learning)


def test_an_off_policy_iteration_shorter_than_a_step_of_every_env_is_refused():
    with pytest.raises(ValueError, match=r"batch_steps \(8\) is below n_envs \(16\)"):
        GaifoConfig(backbone="sac", n_envs=16, batch_steps=8)
    GaifoConfig(backbone="paper", n_envs=16, batch_steps=8)  # on-policy a rollout is what it is


def test_the_reward_forms_are_the_functions_of_d_they_name():
    """With D = P(expert) = sigmoid(-logit): gail -log(1 - D) > 0, log_d log D < 0, airl their sum."""
    torch.manual_seed(0)
    d = Discriminator(2, (8,))
    s, s_next = np.random.default_rng(0).normal(size=(2, 50, 2))
    logit = d(d.inputs(s, s_next)).detach().numpy()
    p_expert = 1 / (1 + np.exp(logit))
    gail, log_d, airl = (d.reward(s, s_next, f) for f in ("gail", "log_d", "airl"))
    assert np.allclose(gail, -np.log(1 - p_expert), atol=1e-5) and np.all(gail > 0)
    assert np.allclose(log_d, np.log(p_expert), atol=1e-5) and np.all(log_d < 0)
    assert np.allclose(airl, log_d + gail, atol=1e-5)


def test_gradient_penalty_is_the_squared_gap_of_the_gradient_norm_to_one():
    """A linear discriminator's gradient is its weight vector everywhere: the penalty is exactly
    (||w|| - 1)^2, 0 at ||w|| = 1."""
    from algos.gaifo import gradient_penalty

    d = Discriminator(2, ())
    lin = d.net[0]
    gen, exp = torch.randn(64, 4), torch.randn(64, 4)
    for norm in (0.5, 1.0, 3.0):
        with torch.no_grad():
            lin.weight.copy_(torch.tensor([[1.0, 2.0, -2.0, 4.0]]) / 5.0 * norm)
        assert gradient_penalty(d, gen, exp).item() == pytest.approx((norm - 1) ** 2, abs=1e-5)


def test_spectral_norm_and_dropout_build_the_discriminator_they_name():
    d = Discriminator(2, (16, 16), dropout=0.5, spectral_norm=True)
    assert sum(isinstance(m, torch.nn.Dropout) for m in d.net) == 2
    for m in d.net:
        if isinstance(m, torch.nn.Linear):
            assert torch.linalg.matrix_norm(m.weight, ord=2).item() == pytest.approx(1.0, rel=0.05)
    x = torch.randn(20, 4)
    d.eval()
    assert torch.equal(d(x), d(x))  # no dropout when it gives rewards
    d.train()
    assert not torch.equal(d(x), d(x))


@pytest.mark.parametrize(
    "options", [{}, {"dropout": 0.5}, {"spectral_norm": True}], ids=["plain", "dropout", "spectral"]
)
def test_the_reward_is_the_eval_modes_and_leaves_the_mode_as_it_was(options):
    """The generator's reward never drops units nor steps spectral norm's power iteration, in
    either mode the discriminator was in, and leaves that mode as it found it."""
    from algos.gaifo import reward_from_logit

    torch.manual_seed(0)
    d = Discriminator(2, (16, 16), **options)
    rng = np.random.default_rng(0)
    s, s_next = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    state = {k: v.clone() for k, v in d.state_dict().items()}
    d.train()
    in_train = d.reward(s, s_next)
    assert d.training
    d.eval()
    in_eval = d.reward(s, s_next)
    assert not d.training
    with torch.no_grad():
        expected = reward_from_logit(d(d.inputs(s, s_next)), "gail").numpy().astype(np.float32)
    assert np.array_equal(in_train, expected) and np.array_equal(in_eval, expected)
    assert all(torch.equal(v, d.state_dict()[k]) for k, v in state.items())  # no power-iteration step


def test_absorbing_state_follows_a_termination_and_expert_pairs_get_the_same_ending():
    """A terminating imitator (Hopper falls): the terminating step leads to the absorbing state,
    one absorbing-to-absorbing step follows and the episode ends as a truncation; a demonstration
    shorter than the horizon ends with the same two pairs, a full one gets only the indicator."""
    from algos.demonstrations import DemonstrationSet, rollout
    from algos.gaifo import AbsorbingState

    hopper = get_setting("hopper")
    env = AbsorbingState(hopper.imitator.make())
    dim = hopper.imitator.make().observation_space.shape[0]
    obs, _ = env.reset(seed=0)
    assert obs.shape == (dim + 1,) and obs[-1] == 0
    steps = 0
    while obs[-1] == 0 and steps < 1000:
        obs, r, terminated, truncated, _ = env.step(np.ones(3))  # full torque: falls within steps
        assert not terminated
        steps += 1
    assert steps < 200 and np.array_equal(obs, AbsorbingState.absorbing(dim))
    obs, r, terminated, truncated, _ = env.step(np.zeros(3))
    assert np.array_equal(obs, AbsorbingState.absorbing(dim)) and r == 0 and truncated and not terminated

    fell = rollout(hopper.imitator.make(), lambda o: np.ones(3), seed=0)
    ds = DemonstrationSet("hopper", "gravity15", hopper.imitator.gym_id, (fell,), 0)
    pairs = ExpertPairs.from_demonstrations([ds], [np.ones(1)], absorbing_horizon=1000)
    assert len(pairs.p) == len(fell) + 1 and pairs.s.shape[1] == dim + 1
    assert np.array_equal(pairs.s_next[-2], AbsorbingState.absorbing(dim))
    assert np.array_equal(pairs.s[-1], pairs.s_next[-1]) and pairs.s[-1][-1] == 1
    assert np.all(pairs.s[:-1, -1] == 0) and np.array_equal(pairs.s[0, :-1], fell.observations[0])
    full = pairs_of([np.ones(2), np.ones(2)], absorbing=True)  # point-mass demonstrations run the horizon
    assert len(full.p) == sum(len(t) for ds in sets() for t in ds.trajectories) and np.all(full.s[:, -1] == 0)


def test_sac_stores_the_absorbing_ending_exactly_beside_normalisation(tmp_path):
    """Off-policy with running normalisation, a terminated episode's last two transitions are stored
    as (s_T-1, absorbing) and (absorbing, absorbing), to the bit: the expert pairs' ending. SB3 by
    itself stores an episode's last next state as VecNormalize's clipped float32 copy, unnormalised.
    benchmarks/absorbing_ending.py, on this trainer's checkpoint, finds them at distance 0."""
    from algos.demonstrations import DemonstrationSet, rollout
    from algos.gaifo import AbsorbingState

    hopper = get_setting("hopper")
    fell = rollout(hopper.imitator.make(), lambda o: np.ones(3), seed=0)
    ds = DemonstrationSet("hopper", "gravity15", hopper.imitator.gym_id, (fell,), 0)
    pairs = ExpertPairs.from_demonstrations([ds], [np.ones(1)], absorbing_horizon=hopper.horizon)
    cfg = tiny("sac", normalize=True, absorbing=True, eval_every=10)
    g = WeightedGaifo(hopper.imitator.make, pairs, cfg, seed=0)
    g.learn()
    buf = g.model.replay_buffer
    obs, nxt = buf.observations[: buf.pos], buf.next_observations[: buf.pos]
    absorbing = AbsorbingState.absorbing(obs.shape[-1] - 1)
    at_abs = obs[..., -1] == 1  # (absorbing, absorbing): the episode's end, a truncation
    into_abs = (obs[..., -1] == 0) & (nxt[..., -1] != 0)  # (s_T-1, absorbing)
    assert at_abs.sum() >= 5 and at_abs.sum() == into_abs.sum()  # a random Hopper falls within steps
    assert np.all(nxt[at_abs] == absorbing) and np.all(nxt[into_abs] == absorbing)
    assert np.all(buf.dones[: buf.pos][at_abs] == 1) and np.all(buf.timeouts[: buf.pos][at_abs] == 1)
    assert np.all(buf.dones[: buf.pos][into_abs] == 0)

    done = tmp_path / "tune" / "harness-done"
    g.save(done / "t.checkpoint")
    final = g.result.curve[-1][1]
    (done / "t.json").write_text(json.dumps({"eval/final_return": final}))
    results = tmp_path / "trials.json"
    results.write_text(json.dumps({"trials": [{"trial": {"method": "oracle", "seed": 0}, "final_return": final}]}))
    out = tmp_path / "ending.json"
    argv = ["--tune-dir", str(tmp_path / "tune"), "--results", str(results), "--json-out", str(out)]
    assert benchmark_module("absorbing_ending").main(argv) == 0
    (row,) = json.loads(out.read_text())["rows"]
    assert row["method"] == "oracle" and row["absorbing_endings"] == at_abs.sum()
    assert row["raw_max"] == 0 and row["standardised_max"] == 0


def test_absorbing_state_keeps_the_terminating_steps_success_flag():
    """The episode's last info is the absorbing step's; it carries the success of the step that
    terminated, which evaluation reads (a robot arm terminates when it reaches its goal)."""
    from algos.demonstrations import episode_outcomes
    from algos.gaifo import AbsorbingState

    class Reaches(gym.Env):
        observation_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float64)
        action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.t = 0
            return np.zeros(2), {}

        def step(self, action):
            self.t += 1
            return np.zeros(2), 1.0, self.t == 3, False, {"is_success": self.t == 3}

    assert episode_outcomes(AbsorbingState(Reaches()), lambda o: np.zeros(1), 2, seed=0) == [(3.0, True)] * 2
    assert episode_outcomes(Reaches(), lambda o: np.zeros(1), 1, seed=0) == [(3.0, True)]


OPTIONS = {
    "paper": {},
    "ppo": {},
    "sac": {},
    "paper, every other option": {
        "disc_spectral_norm": True,
        "disc_dropout": 0.2,
        "reward": "log_d",
        "expert_sampling": "weighted_loss",
        "absorbing": True,
        "normalize": True,
        "disc_gradient_penalty": 1.0,
    },
    "sac, weighted loss": {"expert_sampling": "weighted_loss", "reward": "gail"},
    "ppo, step decay": {"step_decay": 0.5},
    "paper, step decay": {"step_decay": 0.5},
}


@pytest.mark.parametrize("name", list(OPTIONS))
def test_every_backbone_trains_checkpoints_and_resumes(tmp_path, name):
    """Stopped after its first evaluation past step 0, a new trainer on the same folder continues:
    same policy, discriminator, normalisation statistics (and replay buffer off-policy), and it
    ends at the full budget."""
    backbone = name.split(",")[0]
    cfg = tiny(backbone, **OPTIONS[name])
    pairs = pairs_of([np.ones(2), np.ones(2)], absorbing=cfg.absorbing)
    ck = tmp_path / "ckpt"

    def stop_at_first(steps, ret, success, training):
        if steps > 0:
            raise _Stop

    first = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=1, checkpoint_dir=ck)
    with pytest.raises(_Stop):
        first.learn(on_eval=stop_at_first)
    saved_policy = {k: v.clone() for k, v in first.model.policy.state_dict().items()}
    saved_disc = {k: v.clone() for k, v in first.discriminator.state_dict().items()}
    resumed = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=1, checkpoint_dir=ck)
    assert resumed.model.num_timesteps == first.model.num_timesteps and resumed.iteration == first.iteration
    for k, v in resumed.model.policy.state_dict().items():
        assert torch.equal(v, saved_policy[k]), k
    for k, v in resumed.discriminator.state_dict().items():
        assert torch.equal(v, saved_disc[k]), k
    assert resumed.result.training == first.result.training != []  # the diagnostics' history too
    if cfg.normalize:
        assert np.array_equal(resumed.vecnorm.obs_rms.mean, first.vecnorm.obs_rms.mean)
        assert resumed.vecnorm.obs_rms.count == first.vecnorm.obs_rms.count > 1
    if backbone == "sac":
        a, b = first.model.replay_buffer, resumed.model.replay_buffer
        assert b.pos == a.pos > 0 and np.array_equal(b.observations[: b.pos], a.observations[: a.pos])
        assert torch.equal(resumed.model.log_ent_coef, first.model.log_ent_coef)  # the learnt entropy coefficient
        assert not torch.equal(first.model.log_ent_coef, torch.zeros_like(first.model.log_ent_coef))
        fresh = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=1)  # warm-up actions: not step 0's again
        assert not np.array_equal(resumed.model.action_space.sample(), fresh.model.action_space.sample())
    result = resumed.learn()
    assert result.curve[-1][0] == resumed.model.num_timesteps >= cfg.steps
    assert [s for s, _ in result.curve] == sorted({s for s, _ in result.curve})


@pytest.mark.parametrize("backbone", ["paper", "ppo", "sac"])
def test_each_evaluation_is_of_the_policy_after_the_update_its_steps_feed(tmp_path, backbone):
    """SB3 updates the policy between two rollouts: an evaluation at step N waits for the update
    that N's rollout feeds, so each one sees a policy the one before did not, the last one is of
    the policy ``learn`` returns, and the final checkpoint holds that policy."""
    cfg = tiny(backbone)
    pairs = pairs_of([np.ones(2), np.ones(2)], absorbing=cfg.absorbing)
    g = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=3, checkpoint_dir=tmp_path / "ck")
    seen = []

    def snapshot(steps, ret, success, training):
        seen.append((steps, {k: v.clone() for k, v in g.model.policy.state_dict().items()}))

    result = g.learn(on_eval=snapshot)
    final = g.model.policy.state_dict()
    assert [s for s, _ in seen] == [s for s, _ in result.curve] and len(seen) == 4
    assert seen[-1][0] == g.model.num_timesteps >= cfg.steps
    assert all(torch.equal(seen[-1][1][k], v) for k, v in final.items())
    for (_, before), (_, after) in zip(seen, seen[1:]):
        assert any(not torch.equal(before[k], after[k]) for k in before)
    restored = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=3, checkpoint_dir=tmp_path / "ck")
    assert all(torch.equal(v, final[k]) for k, v in restored.model.policy.state_dict().items())


def test_normalisation_statistics_are_what_the_evaluation_sees(tmp_path):
    """The policy is evaluated on observations standardised by the frozen running statistics: the
    restored statistics give the evaluation of before the stop, and other statistics another."""
    cfg = tiny("ppo")
    pairs = pairs_of([np.ones(2), np.ones(2)], absorbing=cfg.absorbing)
    g = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=2, checkpoint_dir=tmp_path / "ck")
    g.learn()
    rms = g.vecnorm.obs_rms
    assert rms.count > cfg.steps and np.all(rms.var > 0)
    before = g.record_eval(cfg.steps)
    restored = WeightedGaifo(SETTING.imitator.make, pairs, cfg, seed=2, checkpoint_dir=tmp_path / "ck")
    assert restored.record_eval(cfg.steps) == before
    mean_before = rms.mean.copy()
    g.record_eval(cfg.steps)
    assert np.array_equal(rms.mean, mean_before)  # evaluating does not update them
    restored.vecnorm.obs_rms.mean = restored.vecnorm.obs_rms.mean + 5.0
    assert restored.record_eval(cfg.steps) != before


@pytest.mark.parametrize("backbone", ["paper", "sac"])
def test_weights_decide_the_expert_pairs_the_discriminator_sees(backbone):
    """One-hot weights on the rotated demonstrator: every expert input of a discriminator step is
    one of its pairs; uniform weights: the ghost's pairs come in too. On-policy and off-policy."""
    s = sets()
    rotated = {tuple(x) for t in s[0].trajectories for x in t.observations[:-1]}
    seen = {}
    for name, w in (("one-hot", [np.ones(2), np.zeros(2)]), ("uniform", [np.ones(2), np.ones(2)])):
        cfg = tiny(backbone, normalize=False, absorbing=False)
        g = WeightedGaifo(SETTING.imitator.make, ExpertPairs.from_demonstrations(s, w), cfg, seed=0)
        g.model.learn(total_timesteps=200 if backbone == "paper" else 100)  # fills the rollout / replay buffer
        recorded = []
        inputs = g.discriminator.inputs

        def record(a, b, inputs=inputs, recorded=recorded):
            recorded.append(a)
            return inputs(a, b)

        g.discriminator.inputs = record
        g.update_discriminator()
        expert_inputs = np.concatenate(recorded[1::2])  # each step: generator pairs, then expert pairs
        seen[name] = np.mean([tuple(x) in rotated for x in expert_inputs])
    assert seen["one-hot"] == 1.0 and seen["uniform"] < 0.9


def test_the_replay_buffer_rewards_by_the_current_discriminator():
    """SAC's sampled batches carry the discriminator's reward on their raw pairs, as it is now."""
    cfg = tiny("sac", normalize=False, absorbing=False, reward="airl")
    g = WeightedGaifo(SETTING.imitator.make, pairs_of([np.ones(2), np.ones(2)]), cfg, seed=0)
    g.model.learn(total_timesteps=100)
    buf = g.model.replay_buffer
    np.random.seed(0)
    batch = buf.sample(32)
    raw_s, raw_next = batch.observations.numpy(), batch.next_observations.numpy()
    assert np.allclose(batch.rewards.numpy()[:, 0], g.discriminator.reward(raw_s, raw_next, "airl"), atol=1e-5)
    with torch.no_grad():
        for p in g.discriminator.parameters():
            p.add_(1.0)
    np.random.seed(0)
    again = buf.sample(32)
    assert torch.equal(again.observations, batch.observations) and not torch.allclose(again.rewards, batch.rewards)


@pytest.mark.parametrize("name", ["trpo", "ppo", "sac"])
def test_the_evaluation_acts_exactly_as_predict_does(name):
    """deterministic_act gives SB3's deterministic predict bit for bit, for one observation and a
    batch, on a trained-looking (perturbed) policy with actions beyond the bounds to clip."""
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_vec_env

    from algos.config import RLConfig
    from algos.rl import deterministic_act, make_algorithm

    env = make_vec_env(lambda: gym.make("Hopper-v5"), n_envs=1)
    model = make_algorithm(name, env, RLConfig(hidden=(64, 64), steps=1000), seed=0)
    torch.manual_seed(0)
    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(torch.randn_like(p) * 0.5)
    act = deterministic_act(model.policy)
    obs = np.random.default_rng(0).normal(size=(200, env.observation_space.shape[0])) * 3
    single = np.stack([act(o) for o in obs])
    expected = np.stack([model.predict(o, deterministic=True)[0] for o in obs])
    assert single.dtype == expected.dtype and np.array_equal(single, expected)
    assert np.array_equal(act(obs), model.predict(obs, deterministic=True)[0])
    # TRPO's and PPO's actions were clipped to the bounds; SAC's tanh saturates towards them
    assert np.any(np.abs(expected) == 1.0) if name != "sac" else np.any(np.abs(expected) > 0.999)
    model.policy.predict = None  # every path runs the actor's layers, not predict
    assert np.array_equal(np.stack([act(o) for o in obs]), expected)


@pytest.mark.parametrize("backbone", ["paper", "ppo", "sac"])
def test_step_decay_shrinks_every_update_to_none_at_the_end(backbone):
    """With step_decay 0.5 each update's step size (TRPO's KL bound, PPO's and SAC's learning rate)
    is the full one over the first half of the budget, then falls linearly to 0: the last update
    leaves the actor as it was. With 0 every update takes the full step."""
    steps = 800

    def run(decay: float) -> tuple[list[tuple[int, float]], bool]:
        cfg = tiny(backbone, steps=steps, step_decay=decay, eval_every=10)
        g = WeightedGaifo(SETTING.imitator.make, pairs_of([np.ones(2), np.ones(2)], cfg.absorbing), cfg, seed=0)
        model, train = g.model, g.model.train
        sizes, last_unchanged = [], [False]

        def recorded_train(*args, **kwargs):
            size = model.target_kl if backbone == "paper" else model.lr_schedule(1.0)
            actor = model.actor if backbone == "sac" else model.policy.action_net
            before = [p.detach().clone() for p in actor.parameters()]
            train(*args, **kwargs)
            sizes.append((model.num_timesteps, size))
            last_unchanged[0] = all(torch.equal(a, p) for a, p in zip(before, actor.parameters(), strict=True))

        model.train = recorded_train
        g.learn()
        return sizes, last_unchanged[0]

    full = 0.01 if backbone == "paper" else GaifoConfig(backbone=backbone).learning_rate
    decayed, unchanged = run(0.5)
    for t, size in decayed:
        assert size == pytest.approx(full * min(1.0, (steps - t) / (0.5 * steps))), t
    assert decayed[-1] == (steps, 0.0) and unchanged
    assert {t for t, s in decayed if s == full} == {t for t, _ in decayed if t <= steps / 2}
    constant, unchanged = run(0.0)
    assert {s for _, s in constant} == {full} and not unchanged


@pytest.mark.parametrize("backbone", ["paper", "ppo"])
def test_step_decay_of_the_length_squares_trpos_bound_and_leaves_a_learning_rate_as_it_is(backbone):
    """``step_decay_of: length``: TRPO's step goes with the square root of its KL bound, so for its
    step length to fall linearly the bound falls with the factor's square; a learning rate is a
    step length already. Set update by update from the steps taken, as ``bound`` is."""
    steps = 800
    sizes: dict[str, list[tuple[int, float]]] = {}
    for of in ("bound", "length"):
        cfg = tiny(backbone, steps=steps, step_decay=0.5, step_decay_of=of, eval_every=10)
        g = WeightedGaifo(SETTING.imitator.make, pairs_of([np.ones(2), np.ones(2)], cfg.absorbing), cfg, seed=0)
        model, train, seen = g.model, g.model.train, sizes.setdefault(of, [])

        def recorded_train(*args, model=model, train=train, seen=seen, **kwargs):
            seen.append((model.num_timesteps, model.target_kl if backbone == "paper" else model.lr_schedule(1.0)))
            train(*args, **kwargs)

        model.train = recorded_train
        g.learn()
    assert [t for t, _ in sizes["bound"]] == [t for t, _ in sizes["length"]]
    full = 0.01 if backbone == "paper" else GaifoConfig(backbone=backbone).learning_rate
    for (t, bound), (_, length) in zip(sizes["bound"], sizes["length"], strict=True):
        factor = min(1.0, (steps - t) / (0.5 * steps))
        assert bound == pytest.approx(full * factor), t
        assert length == pytest.approx(full * factor**2 if backbone == "paper" else full * factor), t
    assert any(0 < b < 1 for b in (s / full for _, s in sizes["bound"]))  # some updates mid-decay
