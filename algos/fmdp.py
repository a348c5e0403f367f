"""The trajectory feasibility MDP (f-MDP) of one demonstrator, its training and its scoring.

State, action space and dynamics are the imitator's. Reset picks a demonstration xi uniformly and
puts the imitator's simulator onto xi's first physics state (with ``windows`` > 1, onto one of its
window starts); the policy sees the current state concatenated with a conditioning vector (the
window's first state, xi's next state, or t/T); the reward
is -f_dis(s_{t+1}, s^d_{t+1}) (times gamma_f^t if pre-discounted); the episode lasts len(xi)
steps (or the f-MDP horizon, if shorter), its end a time limit (``episode_end``) and never
earlier: the imitator's own termination (an unhealthy Hopper) is ignored, its simulator goes on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv

from algos.config import FmdpConfig
from algos.demonstrations import DemonstrationSet
from algos.distances import get_metric
from algos.feasibility import discounted_distance
from algos.nets import EnvFactory
from algos.rl import make_algorithm
from envs.physics import horizontal_root_dims, set_state, velocity_dims


def _conditioning(config: FmdpConfig, demo_obs: np.ndarray, start: int, t: int, length: int) -> np.ndarray:
    """The policy's extra input at index ``t`` of a demonstration, in the episode of ``length``
    steps from ``start``."""
    kind = config.conditioning
    if kind == "initial":
        return demo_obs[start]
    if kind == "next":
        return demo_obs[min(t + 1, len(demo_obs) - 1)]
    if kind == "time":
        return np.array([(t - start) / length if config.time_along == "episode" else t / (len(demo_obs) - 1)])
    raise ValueError(f"unknown conditioning {kind!r} (known: initial, next, time)")


def distance_dims(env: gym.Env, obs_dim: int, config: FmdpConfig) -> np.ndarray:
    """Indices of the observation that f_dis compares: those the environment names
    (``distance_dims``: the robot arm's end-effector position), or all; without the horizontal root
    position and / or the velocities where the options say so."""
    drop = set(horizontal_root_dims(env) if config.root_position == "ignore" else ())
    drop |= set(velocity_dims(env) if config.velocities == "ignore" else ())
    named = getattr(env.unwrapped, "distance_dims", None)
    dims = range(obs_dim) if named is None else named
    return np.array([i for i in dims if i not in drop], dtype=np.int64)


def excursions(make_imitator: EnvFactory, demos: DemonstrationSet, config: FmdpConfig) -> np.ndarray:
    """E(xi) per demonstration: D of a rollout that never leaves the window's first state, i.e.
    sum_t gamma_f^t f_dis(s^d_start, s^d_{start+t}) over D's horizon and coordinates, averaged over
    the windows as D is, and with D's rule for a demonstration that ended early
    (``config.unequal_lengths``, against the same full horizon), so that D / E of a short
    demonstration is the ratio of the same steps. (N,); data only, no simulation."""
    probe = make_imitator()
    keep = distance_dims(probe, demos.obs_dim, config)
    full = full_horizon(probe, demos, config)
    probe.close()
    out = np.empty(len(demos))
    for i, tr in enumerate(demos.trajectories):
        h = config.horizon_steps(len(tr))
        sums = []
        for start in config.window_starts(len(tr)):
            obs = tr.observations[start : start + h + 1][:, keep]
            still = np.broadcast_to(obs[:1], obs.shape)
            sums.append(
                discounted_distance(still, obs, config.gamma_f, config.metric, None, config.unequal_lengths, full)
            )
        out[i] = float(np.mean(sums))
    return out


class FeasibilityMDP(gym.Env):
    """f-MDP over an imitator env that ``envs.physics.set_state`` can put onto a stored state.

    obs: (obs_dim + cond_dim,), the imitator's observation ++ the conditioning vector. An episode
    starts on one of xi's ``config.window_starts`` and lasts ``config.horizon_steps(len(xi))`` steps.
    """

    def __init__(self, make_imitator: EnvFactory, demos: DemonstrationSet, config: FmdpConfig) -> None:
        self.env = make_imitator()
        self.demos = demos
        self.config = config
        self._distance = get_metric(config.metric)
        obs_dim = demos.obs_dim
        self.distance_dims = distance_dims(self.env, obs_dim, config)
        cond_dim = 1 if config.conditioning == "time" else obs_dim
        self.observation_space = spaces.Box(-np.inf, np.inf, (obs_dim + cond_dim,), np.float64)
        self.action_space = self.env.action_space
        self._demo = demos.trajectories[0]
        self._length = config.horizon_steps(len(self._demo))
        self._shift = np.zeros(obs_dim + cond_dim)
        self._scale = np.ones(obs_dim + cond_dim)
        if config.normalize:
            all_obs = np.concatenate([tr.observations for tr in demos.trajectories])
            mean, std = all_obs.mean(axis=0), all_obs.std(axis=0)
            std = np.where(std > 1e-6, std, 1.0)
            self._shift[:obs_dim], self._scale[:obs_dim] = mean, std
            if config.conditioning != "time":
                self._shift[obs_dim:], self._scale[obs_dim:] = mean, std
        self._start = 0
        self._t = 0
        self._obs: np.ndarray = self._demo.observations[0]

    @property
    def current_observation(self) -> np.ndarray:
        """The imitator's observation now (without the conditioning)."""
        return self._obs

    @property
    def next_target(self) -> np.ndarray:
        """The demonstration's state that the next step is compared with (its last, at the end)."""
        return self._demo.observations[min(self._start + self._t + 1, len(self._demo))]

    def _full_obs(self) -> np.ndarray:
        cond = _conditioning(self.config, self._demo.observations, self._start, self._start + self._t, self._length)
        return (np.concatenate([self._obs, cond]) - self._shift) / self._scale

    def reset_to(self, index: int, seed: int | None = None, start: int = 0) -> np.ndarray:
        """Start on demonstration ``index`` at its state ``start`` (scoring uses this; reset draws
        the demonstration and one of its window starts uniformly)."""
        self._demo = self.demos.trajectories[index]
        self._length = self.config.horizon_steps(len(self._demo))
        self._start = int(start)
        if not 0 <= self._start <= len(self._demo) - self._length:
            raise ValueError(f"start {start} leaves less than {self._length} steps of demonstration {index}")
        self._t = 0
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        self.env.reset(seed=seed)
        self._obs = set_state(self.env, self._demo.states[self._start])
        return self._full_obs()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        index = int(self.np_random.integers(len(self.demos)))
        starts = self.config.window_starts(len(self.demos.trajectories[index]))
        start = int(starts[self.np_random.integers(len(starts))]) if len(starts) > 1 else 0
        return self.reset_to(index, start=start), {}

    def step(self, action: np.ndarray):
        obs, _, _, _, _ = self.env.step(action)  # the imitator's own reward and end are ignored
        self._obs = np.asarray(obs, dtype=np.float64)
        target = self._demo.observations[self._start + self._t + 1]
        keep = self.distance_dims
        reward = -float(self._distance(self._obs[keep], target[keep]))
        if self.config.prediscount:
            reward *= self.config.gamma_f**self._t
        self._t += 1
        end = self._t >= self._length
        terminated = end and self.config.episode_end == "terminated"
        return self._full_obs(), reward, terminated, end and not terminated, {}


def train_fmdp(
    make_imitator: EnvFactory,
    demos: DemonstrationSet,
    config: FmdpConfig,
    seed: int,
    callback: Any = None,
) -> BaseAlgorithm:
    """Train the f-MDP policy of one demonstrator for ``config.steps`` environment steps."""
    venv = DummyVecEnv([lambda: FeasibilityMDP(make_imitator, demos, config) for _ in range(config.n_envs)])
    venv.seed(seed)
    model = make_algorithm(config.rl, venv, config, seed)
    model.learn(total_timesteps=config.steps, callback=callback)
    return model


@dataclass(frozen=True)
class Scores:
    """What scoring one demonstrator gives.

    distances: (N,) D per demonstration (mean over K rollouts); sim_steps: simulator steps taken;
    example: index of the demonstration with the median D, its first rollout and its demonstration
    over the scored horizon, each (H+1, obs_dim).
    """

    distances: np.ndarray
    sim_steps: int
    example_index: int
    example_rollout: np.ndarray
    example_demo: np.ndarray


def rollout_all(
    policy: BaseAlgorithm,
    make_imitator: EnvFactory,
    demos: DemonstrationSet,
    config: FmdpConfig,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Deterministic f-MDP rollouts from every window start of every demonstration, ``config.rollouts``
    each.

    Items are (demonstration i, window j), item i * W + j, W = ``config.windows`` (with W = 1 the
    items are the demonstrations). Jobs (item, rollout k) run ``config.score_batch`` at a time in
    lockstep, one batched policy forward per step, on envs reused across batches. Rollout k of item
    m resets its simulator with seed ``seed + k * M + m`` (stochastic dynamics draw from it; M
    items). Returns (rollout obs (K, M, H+1, obs_dim), demo obs (M, H+1, obs_dim), mask (M, H+1))
    with H the longest horizon.
    """
    k_rollouts = config.rollouts
    items = [(i, int(s)) for i, tr in enumerate(demos.trajectories) for s in config.window_starts(len(tr))]
    m = len(items)
    lengths = np.array([config.horizon_steps(len(demos.trajectories[i])) for i, _ in items])
    h_max = int(lengths.max())
    obs_dim = demos.obs_dim
    target = np.zeros((m, h_max + 1, obs_dim))
    mask = np.zeros((m, h_max + 1), dtype=bool)
    for j, (i, start) in enumerate(items):
        target[j, : lengths[j] + 1] = demos.trajectories[i].observations[start : start + lengths[j] + 1]
        mask[j, : lengths[j] + 1] = True
    rolled = np.zeros((k_rollouts, m, h_max + 1, obs_dim))
    jobs = [(k, j) for k in range(k_rollouts) for j in range(m)]
    envs = [FeasibilityMDP(make_imitator, demos, config) for _ in range(min(config.score_batch, len(jobs)))]
    for first in range(0, len(jobs), len(envs)):
        batch = jobs[first : first + len(envs)]
        obs = np.stack(
            [env.reset_to(items[j][0], seed=seed + k * m + j, start=items[j][1]) for env, (k, j) in zip(envs, batch)]
        )
        for env, (k, j) in zip(envs, batch):
            rolled[k, j, 0] = env.current_observation
        active = np.ones(len(batch), dtype=bool)
        for t in range(int(lengths[[j for _, j in batch]].max())):
            actions, _ = policy.predict(obs, deterministic=True)
            for b in np.flatnonzero(active):
                k, j = batch[b]
                obs[b], _, terminated, truncated, _ = envs[b].step(actions[b])
                rolled[k, j, t + 1] = envs[b].current_observation
                active[b] = not (terminated or truncated)
    for env in envs:
        env.env.close()
    return rolled, target, mask


def episode_limit(env: gym.Env) -> int | None:
    """The imitator's episode limit: its registered ``max_episode_steps``, or the horizon of an
    environment that ends its own episodes (the point mass); None where it has neither."""
    if env.spec is not None and env.spec.max_episode_steps is not None:
        return int(env.spec.max_episode_steps)
    horizon = getattr(env.unwrapped, "horizon", None)
    return int(horizon) if isinstance(horizon, int) else None


def full_horizon(env: gym.Env, demos: DemonstrationSet, config: FmdpConfig) -> int:
    """D's horizon for a demonstration that did not end early: that of the imitator's episode
    limit, else of the demonstrator's longest demonstration (``unequal_lengths``' full_steps)."""
    return config.horizon_steps(episode_limit(env) or max(len(tr) for tr in demos.trajectories))


def score_demonstrations(
    policy: BaseAlgorithm,
    make_imitator: EnvFactory,
    demos: DemonstrationSet,
    config: FmdpConfig,
    seed: int = 0,
) -> Scores:
    """D(xi) for every demonstration xi of this demonstrator (mean over K rollouts and W windows),
    and an example (the median demonstration's first window)."""
    rolled, target, mask = rollout_all(policy, make_imitator, demos, config, seed)
    probe = make_imitator()
    keep = distance_dims(probe, demos.obs_dim, config)
    full = full_horizon(probe, demos, config)
    probe.close()
    per_rollout = np.stack(
        [
            discounted_distance(
                r[..., keep], target[..., keep], config.gamma_f, config.metric, mask, config.unequal_lengths, full
            )
            for r in rolled
        ]
    )  # (K, M)
    d = per_rollout.mean(axis=0).reshape(len(demos), config.windows).mean(axis=1)  # (N,)
    order = np.argsort(d, kind="stable")
    i = int(order[len(order) // 2])
    first = i * config.windows  # its first window (from s^d_0)
    h = int(mask[first].sum())
    return Scores(
        distances=d,
        sim_steps=int((mask.sum() - len(mask)) * config.rollouts),
        example_index=i,
        example_rollout=rolled[0, first, :h].copy(),
        example_demo=target[first, :h].copy(),
    )
