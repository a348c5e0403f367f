"""The f-MDP wrapper and scoring, checked against what they must do on the point-mass world."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from algos.config import FmdpConfig
from algos.demonstrations import Trajectory
from algos.experts import scripted_demonstrations
from algos.fmdp import FeasibilityMDP, episode_limit, excursions, score_demonstrations
from envs import get_setting
from envs.pointmass import STEP_LENGTH, PointMassEnv

SETTING = get_setting("pointmass")


def demos_of(name: str, n: int = 3):
    d = SETTING.demonstrator(name)
    return scripted_demonstrations(d.variant.make(), SETTING.name, name, d.expert["route"], n, seed=7)


class ReplayPolicy:
    """The imitator's best action towards the demonstration's next state (its feasible replay).

    Reads the current demonstration from each f-MDP env, so it works batched like an SB3 model.
    """

    def __init__(self, envs):
        self.envs = envs

    def predict(self, obs, deterministic=True):
        actions = []
        for env, _ in zip(self.envs, obs):
            target = env.next_target
            actions.append(np.clip((target - env.current_observation) / STEP_LENGTH, -1, 1))
        return np.array(actions), None


@pytest.mark.parametrize("conditioning,width", [("initial", 4), ("next", 4), ("time", 3)])
def test_reset_puts_the_imitator_on_the_demonstrations_first_state(conditioning, width):
    demos = demos_of("weak")
    env = FeasibilityMDP(SETTING.imitator.make, demos, FmdpConfig(conditioning=conditioning, normalize=False))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (width,)
    starts = [tr.observations[0] for tr in demos.trajectories]
    assert any(np.array_equal(obs[:2], s) for s in starts)
    if conditioning == "initial":
        assert np.array_equal(obs[2:], obs[:2])


def test_policy_input_is_standardised_by_the_demonstrations_statistics():
    demos = demos_of("ghost", 3)
    raw = FeasibilityMDP(SETTING.imitator.make, demos, FmdpConfig(normalize=False))
    norm = FeasibilityMDP(SETTING.imitator.make, demos, FmdpConfig(normalize=True))
    o_raw, _ = raw.reset(seed=4)
    o_norm, _ = norm.reset(seed=4)
    all_obs = np.concatenate([tr.observations for tr in demos.trajectories])
    mean, std = all_obs.mean(0), all_obs.std(0)
    assert np.allclose(o_norm, (o_raw - np.tile(mean, 2)) / np.tile(std, 2))
    a = np.array([0.3, -0.2])
    _, r_raw, *_ = raw.step(a)
    _, r_norm, *_ = norm.step(a)
    assert r_raw == r_norm  # the reward is on raw states


def test_episode_lasts_the_demonstration_and_rewards_are_minus_distance():
    demos = demos_of("ghost", 1)
    cfg = FmdpConfig(prediscount=False)
    env = FeasibilityMDP(SETTING.imitator.make, demos, cfg)
    env.reset(seed=0)
    steps, total = 0, 0.0
    done = False
    while not done:
        _, r, terminated, truncated, _ = env.step(np.array([0.0, 0.0]))
        assert r <= 0 and not terminated
        total += r
        steps += 1
        done = truncated
    assert steps == len(demos.trajectories[0])
    demo = demos.trajectories[0].observations
    assert total == pytest.approx(-np.linalg.norm(demo[1:] - demo[0], axis=1).sum())


def test_prediscount_scales_step_t_by_gamma_to_the_t():
    demos = demos_of("rotated", 1)
    plain = FeasibilityMDP(SETTING.imitator.make, demos, FmdpConfig(prediscount=False, gamma_f=0.5))
    disc = FeasibilityMDP(SETTING.imitator.make, demos, FmdpConfig(prediscount=True, gamma_f=0.5))
    plain.reset(seed=0)
    disc.reset(seed=0)
    for t in range(4):
        rp = plain.step(np.zeros(2))[1]
        rd = disc.step(np.zeros(2))[1]
        assert rd == pytest.approx(rp * 0.5**t)


def test_feasible_demonstrations_score_zero_under_replay_infeasible_do_not(monkeypatch):
    """D = 0 exactly when the imitator can follow the demonstration; > 0 when it cannot."""
    cfg = FmdpConfig(gamma_f=0.99)
    scores = {
        name: _replay_scores(demos_of(name), cfg, SETTING.imitator.make, monkeypatch=monkeypatch).distances
        for name in ("rotated", "weak", "fast", "ghost")
    }
    assert np.allclose(scores["rotated"], 0.0, atol=1e-9)
    assert np.allclose(scores["weak"], 0.0, atol=1e-9)
    assert np.all(scores["fast"] > 1.0)
    assert np.all(scores["ghost"] > 1.0)


class _LazyReplay:
    def __init__(self, made):
        self.made = made

    def predict(self, obs, deterministic=True):
        return ReplayPolicy(self.made).predict(obs, deterministic)


def _replay_scores(demos, cfg, make_imitator, seed=0, monkeypatch=None, policy=_LazyReplay):
    """Scores with ``policy(envs)`` acting on the f-MDP envs that scoring creates."""
    import algos.fmdp as fmdp

    made = []
    original = fmdp.FeasibilityMDP

    class Recording(original):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            made.append(self)

    monkeypatch.setattr(fmdp, "FeasibilityMDP", Recording)
    try:
        return score_demonstrations(policy(made), make_imitator, demos, cfg, seed)
    finally:
        monkeypatch.setattr(fmdp, "FeasibilityMDP", original)


def test_the_full_horizon_is_the_imitators_episode_limit_registered_or_its_own():
    """What D's unequal-length rules count a short demonstration against: MuJoCo's registered
    limit, and the point mass's own horizon (it has no registered one)."""
    for name, steps in (("pointmass", 50), ("hopper", 1000)):
        env = get_setting(name).imitator.make()
        assert episode_limit(env) == steps, name
        env.close()


def test_auto_horizon_drops_under_a_thousandth_of_the_discount_mass():
    assert FmdpConfig(gamma_f=0.9).horizon_steps(1000) == 66
    assert FmdpConfig(gamma_f=0.99).horizon_steps(1000) == 688
    assert FmdpConfig(gamma_f=0.99).horizon_steps(50) == 50
    assert FmdpConfig(gamma_f=1.0).horizon_steps(1000) == 1000
    assert FmdpConfig(horizon="full").horizon_steps(1000) == 1000
    assert FmdpConfig(horizon=7).horizon_steps(1000) == 7
    for g in (0.9, 0.95, 0.99):
        h = FmdpConfig(gamma_f=g).horizon_steps(10**6)
        assert g**h <= 1e-3 < g ** (h - 1)


def test_a_fixed_horizon_ends_the_episode_and_the_sum(monkeypatch):
    demos = demos_of("ghost", 2)
    cfg = FmdpConfig(horizon=5, prediscount=False)
    env = FeasibilityMDP(SETTING.imitator.make, demos, cfg)
    env.reset(seed=0)
    steps = 0
    while not env.step(np.zeros(2))[3]:
        steps += 1
    assert steps + 1 == 5
    short = _replay_scores(demos, cfg, SETTING.imitator.make, monkeypatch=monkeypatch)
    full = _replay_scores(
        demos, FmdpConfig(horizon="full", prediscount=False), SETTING.imitator.make, monkeypatch=monkeypatch
    )
    assert short.sim_steps == 2 * 5 and short.example_rollout.shape == (6, 2)
    assert np.all(short.distances < full.distances)


def test_k_rollouts_average_out_stochastic_dynamics(monkeypatch):
    """Under noisy dynamics D of one rollout depends on the draw; the mean of K draws much less."""
    demos = demos_of("weak", 4)
    noisy = lambda: PointMassEnv(noise=0.05)  # noqa: E731

    def spread(k):
        cfg = FmdpConfig(gamma_f=0.99, rollouts=k)
        d = np.stack([_replay_scores(demos, cfg, noisy, seed=s, monkeypatch=monkeypatch).distances for s in range(6)])
        return d.std(axis=0).mean(), d

    s1, d1 = spread(1)
    s16, d16 = spread(16)
    assert s1 > 0 and s16 < 0.5 * s1
    assert abs(d16.mean() - d1.mean()) < 3 * s1
    # deterministic dynamics: K rollouts are K copies of one
    det = [
        _replay_scores(demos, FmdpConfig(rollouts=k), SETTING.imitator.make, monkeypatch=monkeypatch) for k in (1, 3)
    ]
    assert np.allclose(det[0].distances, det[1].distances) and det[1].sim_steps == 3 * det[0].sim_steps


@pytest.mark.parametrize("rl", ["trpo", "ppo", "sac"])
def test_each_rl_algorithm_trains_and_scores_an_fmdp(rl):
    from algos.fmdp import train_fmdp

    demos = demos_of("weak", 3)
    cfg = FmdpConfig(rl=rl, steps=400, batch_steps=100, n_envs=2, gamma_f=0.99)
    model = train_fmdp(SETTING.imitator.make, demos, cfg, seed=0)
    assert model.num_timesteps >= 400
    scores = score_demonstrations(model, SETTING.imitator.make, demos, cfg)
    assert scores.distances.shape == (3,) and np.all(np.isfinite(scores.distances))
    assert np.all(scores.distances >= 0)


class _ActionReplay:
    """Plays each f-MDP env's demonstration actions open loop (the demonstrator's own actions)."""

    def __init__(self, made):
        self.made = made

    def predict(self, obs, deterministic=True):
        return np.stack([env._demo.actions[env._t] for env, _ in zip(self.made, obs)]), None


@pytest.mark.parametrize(
    "setting,option,dropped,kept",
    [
        ("halfcheetah-first", "root_position", (0,), 1),
        ("swimmer", "root_position", (0, 1), 2),
        ("halfcheetah-first", "velocities", tuple(range(9, 18)), 0),
        ("hopper", "velocities", tuple(range(6, 12)), 1),
    ],
)
def test_ignored_coordinates_leave_the_distance_and_nothing_else_does(setting, option, dropped, kept, monkeypatch):
    """Real MuJoCo: a demonstration recorded on the imitator, whose observations then lag behind in
    one coordinate alone, costs exactly that lag under 'count' and nothing under 'ignore' when the
    option drops that coordinate (the horizontal root position; the velocities); a lag in a kept
    coordinate costs the same under both."""
    from algos.demonstrations import DemonstrationSet, Trajectory, rollout
    from envs.physics import horizontal_root_dims, velocity_dims

    imitator = get_setting(setting).imitator
    env = imitator.make()
    assert {"root_position": horizontal_root_dims, "velocities": velocity_dims}[option](env) == dropped
    rng = np.random.default_rng(0)
    tr = rollout(
        gym.wrappers.TimeLimit(env, max_episode_steps=30),
        lambda obs: rng.uniform(-1, 1, env.action_space.shape),
        seed=0,
    )
    lag = 0.1 * np.arange(len(tr.observations))

    def lagged(dim):
        obs = tr.observations.copy()
        obs[:, dim] -= lag
        return DemonstrationSet(
            setting, "lagged", imitator.gym_id, (Trajectory(obs, tr.states, tr.actions, tr.rewards),)
        )

    def score(demos, mode):
        cfg = FmdpConfig(gamma_f=0.9, horizon="full", **{option: mode})
        return _replay_scores(demos, cfg, imitator.make, monkeypatch=monkeypatch, policy=_ActionReplay).distances[0]

    discounted_lag = float((lag * 0.9 ** np.arange(len(lag))).sum())
    for dim in dropped:
        assert score(lagged(dim), "ignore") == pytest.approx(0.0, abs=1e-9)
        assert score(lagged(dim), "count") == pytest.approx(discounted_lag, rel=1e-9)
    assert score(lagged(kept), "ignore") == pytest.approx(discounted_lag, rel=1e-9)
    assert score(lagged(kept), "count") == pytest.approx(discounted_lag, rel=1e-9)
    # and the f-MDP's own reward agrees: the lag alone, counted or not
    for mode, expected in (("count", lag[1]), ("ignore", 0.0)):
        f = FeasibilityMDP(imitator.make, lagged(dropped[0]), FmdpConfig(prediscount=False, **{option: mode}))
        f.reset_to(0, seed=0)
        assert -f.step(tr.actions[0])[1] == pytest.approx(expected, abs=1e-9)


class _StandStill:
    """A tracker that never moves: zero action on the point mass."""

    def __init__(self, made):
        pass

    def predict(self, obs, deterministic=True):
        return np.zeros((len(obs), 2)), None


@pytest.mark.parametrize("metric,windows", [("l2", 1), ("l1", 1), ("l2", 3)])
def test_excursion_is_the_d_of_a_tracker_that_never_leaves_the_start(monkeypatch, metric, windows):
    """E, computed from the data alone, equals the D that real scoring gives a rollout staying on
    each window's first state; the fast demonstrator moves further, so its E is larger; a replay's
    D / E is 0."""
    cfg = FmdpConfig(gamma_f=0.9, metric=metric, windows=windows, horizon=8)
    exc = {}
    for name in ("weak", "fast"):
        demos = demos_of(name)
        exc[name] = excursions(SETTING.imitator.make, demos, cfg)
        still = _replay_scores(demos, cfg, SETTING.imitator.make, monkeypatch=monkeypatch, policy=_StandStill)
        assert exc[name].shape == (len(demos),)
        assert np.allclose(exc[name], still.distances, rtol=1e-9, atol=1e-12)
    assert np.all(exc["fast"] > 1.5 * exc["weak"].max())
    replay = _replay_scores(demos_of("weak"), cfg, SETTING.imitator.make, monkeypatch=monkeypatch)
    assert np.allclose(replay.distances / exc["weak"], 0.0, atol=1e-9)


@pytest.mark.parametrize("rule", ["mass", "last"])
def test_a_short_demonstrations_excursion_fills_its_missing_steps_as_its_d_does(monkeypatch, rule):
    """A demonstration that ended early (here cut to 10 of its transitions): its E takes D's rule
    for the missing steps against the same full horizon, so it still equals the D that scoring
    gives a rollout staying on its first state, and D / E is the ratio of the same steps."""
    full = demos_of("fast", 2)
    tr = full.trajectories[1]
    cut = Trajectory(tr.observations[:11], tr.states[:11], tr.actions[:10], tr.rewards[:10])
    demos = dataclasses.replace(full, trajectories=(full.trajectories[0], cut))
    cfg = FmdpConfig(gamma_f=0.9, unequal_lengths=rule)
    exc = excursions(SETTING.imitator.make, demos, cfg)
    still = _replay_scores(demos, cfg, SETTING.imitator.make, monkeypatch=monkeypatch, policy=_StandStill)
    assert np.allclose(exc, still.distances, rtol=1e-9, atol=1e-12)
    summed = excursions(SETTING.imitator.make, demos, cfg.model_copy(update={"unequal_lengths": "sum"}))
    assert exc[0] == pytest.approx(summed[0]) and exc[1] > summed[1]  # only the short one's is filled


def test_windows_start_evenly_over_the_demonstration_and_score_every_window(monkeypatch):
    """W windows start at 0 ... T - H; reset starts training episodes on them (and nowhere else),
    conditioned on the window's first state; a replay scores 0 on every window of a feasible
    demonstration, and an infeasible one's D is the mean of its windows' sums."""
    demos = demos_of("fast", 2)
    length = len(demos.trajectories[0])
    cfg = FmdpConfig(horizon=5, windows=4, conditioning="initial")
    starts = cfg.window_starts(length)
    assert starts[0] == 0 and starts[-1] == length - 5 and len(starts) == 4
    assert np.all(np.diff(starts) > 0)
    assert FmdpConfig().window_starts(length).tolist() == [0]
    env = FeasibilityMDP(SETTING.imitator.make, demos, cfg)
    env.reset(seed=1)
    seen = set()
    for _ in range(40):
        obs, _ = env.reset()
        seen.add(env._start)
        tr = env._demo
        assert np.array_equal(env.current_observation, tr.observations[env._start])
        assert np.array_equal(obs[2:], tr.observations[env._start])  # conditioned on the window
        ends = [env.step(np.zeros(2))[3] for _ in range(5)]
        assert ends == [False] * 4 + [True]
    assert seen <= set(starts.tolist()) and len(seen) > 1
    with pytest.raises(ValueError, match="leaves less than"):
        env.reset_to(0, seed=0, start=length - 4)

    weak = _replay_scores(demos_of("weak", 2), cfg, SETTING.imitator.make, monkeypatch=monkeypatch)
    assert np.allclose(weak.distances, 0.0, atol=1e-9)
    windowed = _replay_scores(demos, cfg, SETTING.imitator.make, monkeypatch=monkeypatch)
    assert windowed.sim_steps == 2 * 4 * 5
    per_window = []
    for start in starts:
        one = FmdpConfig(horizon=5)
        shifted = dataclasses.replace(
            demos,
            trajectories=tuple(
                Trajectory(tr.observations[start:], tr.states[start:], tr.actions[start:], tr.rewards[start:])
                for tr in demos.trajectories
            ),
        )
        per_window.append(_replay_scores(shifted, one, SETTING.imitator.make, monkeypatch=monkeypatch).distances)
    assert np.all(windowed.distances > 0)
    assert np.allclose(windowed.distances, np.mean(per_window, axis=0), rtol=1e-9)


@pytest.mark.parametrize("episode_end", ["truncated", "terminated"])
def test_the_episode_end_is_a_time_limit_or_as_the_papers_code_a_termination(episode_end, monkeypatch):
    from stable_baselines3.common.vec_env import DummyVecEnv

    demos = demos_of("weak", 2)
    cfg = FmdpConfig(episode_end=episode_end, horizon=5, gamma_f=0.99)
    venv = DummyVecEnv([lambda: FeasibilityMDP(SETTING.imitator.make, demos, cfg)])
    venv.seed(0)
    venv.reset()
    for _ in range(4):
        _, _, done, _ = venv.step(np.zeros((1, 2)))
        assert not done[0]
    _, _, done, infos = venv.step(np.zeros((1, 2)))
    assert done[0]
    # what SB3 reads to bootstrap the last value (on-policy and in the replay buffer): a time limit
    # bootstraps it, the paper's termination does not
    assert infos[0]["TimeLimit.truncated"] is (episode_end == "truncated")
    # scoring is the same either way
    fast = demos_of("fast", 2)
    as_limit = _replay_scores(
        fast, cfg.model_copy(update={"episode_end": "truncated"}), SETTING.imitator.make, monkeypatch=monkeypatch
    )
    scored = _replay_scores(fast, cfg, SETTING.imitator.make, monkeypatch=monkeypatch)
    assert np.array_equal(scored.distances, as_limit.distances) and np.all(scored.distances > 0)


@pytest.mark.parametrize("time_along", ["demonstration", "episode"])
def test_time_conditioning_measures_the_demonstration_or_the_episode(time_along):
    demos = demos_of("rotated", 1)
    length = len(demos.trajectories[0])
    cfg = FmdpConfig(conditioning="time", time_along=time_along, horizon=4, windows=2)
    env = FeasibilityMDP(SETTING.imitator.make, demos, cfg)
    start = int(cfg.window_starts(length)[1])
    assert start > 0
    seen = [env.reset_to(0, seed=0, start=start)[-1]]
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(np.zeros(2))
        seen.append(obs[-1])
        done = terminated or truncated
    if time_along == "episode":  # 0 at the episode's start, 1 at its end, whatever the window
        assert seen == pytest.approx([0.0, 0.25, 0.5, 0.75, 1.0])
    else:  # the index along the whole demonstration, over its length in transitions
        assert seen == pytest.approx([(start + t) / length for t in range(5)])
