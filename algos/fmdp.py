"""The trajectory feasibility MDP (f-MDP) of one demonstrator, its training and its scoring.

State, action space and dynamics are the imitator's. Reset picks a demonstration xi uniformly and
puts the imitator's simulator onto xi's first physics state; the policy sees the current state
concatenated with a conditioning vector (xi's initial state, its next state, or t/T); the reward
is -f_dis(s_{t+1}, s^d_{t+1}) (times gamma_f^t if pre-discounted); the episode lasts len(xi)
steps with no early termination.
"""

from __future__ import annotations

from collections.abc import Callable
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
from algos.rl import make_algorithm
from envs.physics import set_state

EnvFactory = Callable[[], gym.Env]


def _conditioning(kind: str, demo_obs: np.ndarray, t: int) -> np.ndarray:
    if kind == "initial":
        return demo_obs[0]
    if kind == "next":
        return demo_obs[min(t + 1, len(demo_obs) - 1)]
    if kind == "time":
        return np.array([t / (len(demo_obs) - 1)])
    raise ValueError(f"unknown conditioning {kind!r} (known: initial, next, time)")


class FeasibilityMDP(gym.Env):
    """f-MDP over an imitator env that ``envs.physics.set_state`` can put onto a stored state.

    obs: (obs_dim + cond_dim,), the imitator's observation ++ the conditioning vector.
    """

    def __init__(self, make_imitator: EnvFactory, demos: DemonstrationSet, config: FmdpConfig) -> None:
        self.env = make_imitator()
        self.demos = demos
        self.config = config
        self._distance = get_metric(config.metric)
        obs_dim = demos.obs_dim
        cond_dim = 1 if config.conditioning == "time" else obs_dim
        self.observation_space = spaces.Box(-np.inf, np.inf, (obs_dim + cond_dim,), np.float64)
        self.action_space = self.env.action_space
        self._demo = demos.trajectories[0]
        self._t = 0
        self._obs: np.ndarray = self._demo.observations[0]

    def _full_obs(self) -> np.ndarray:
        cond = _conditioning(self.config.conditioning, self._demo.observations, self._t)
        return np.concatenate([self._obs, cond])

    def reset_to(self, index: int) -> np.ndarray:
        """Start on demonstration ``index`` (scoring uses this; reset draws it uniformly)."""
        self._demo = self.demos.trajectories[index]
        self._t = 0
        self.env.reset(seed=int(self.np_random.integers(2**31)))
        self._obs = set_state(self.env, self._demo.states[0])
        return self._full_obs()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        return self.reset_to(int(self.np_random.integers(len(self.demos)))), {}

    def step(self, action: np.ndarray):
        obs, _, _, _, _ = self.env.step(action)  # the imitator's own reward and end are ignored
        self._obs = np.asarray(obs, dtype=np.float64)
        target = self._demo.observations[self._t + 1]
        reward = -float(self._distance(self._obs, target))
        if self.config.prediscount:
            reward *= self.config.gamma_f**self._t
        self._t += 1
        truncated = self._t >= len(self._demo)
        return self._full_obs(), reward, False, truncated, {}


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


def rollout_all(
    policy: BaseAlgorithm,
    make_imitator: EnvFactory,
    demos: DemonstrationSet,
    config: FmdpConfig,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Deterministic f-MDP rollouts from every demonstration's s^d_0, all in lockstep.

    One batched policy forward per time step for all N trajectories. Returns
    (rollout obs (N, T_max+1, obs_dim), demo obs (N, T_max+1, obs_dim), mask (N, T_max+1)).
    """
    n = len(demos)
    t_max = max(len(tr) for tr in demos.trajectories)
    obs_dim = demos.obs_dim
    envs = [FeasibilityMDP(make_imitator, demos, config) for _ in range(n)]
    rolled = np.zeros((n, t_max + 1, obs_dim))
    target = np.zeros((n, t_max + 1, obs_dim))
    mask = np.zeros((n, t_max + 1), dtype=bool)
    obs = np.zeros((n, envs[0].observation_space.shape[0]))
    for i, (env, tr) in enumerate(zip(envs, demos.trajectories)):
        env.reset(seed=seed + i)
        obs[i] = env.reset_to(i)
        target[i, : len(tr) + 1] = tr.observations
        mask[i, : len(tr) + 1] = True
        rolled[i, 0] = env._obs
    active = np.ones(n, dtype=bool)
    for t in range(t_max):
        actions, _ = policy.predict(obs, deterministic=True)
        for i in np.flatnonzero(active):
            obs[i], _, _, truncated, _ = envs[i].step(actions[i])
            rolled[i, t + 1] = envs[i]._obs
            if truncated:
                active[i] = False
    return rolled, target, mask


def score_demonstrations(
    policy: BaseAlgorithm,
    make_imitator: EnvFactory,
    demos: DemonstrationSet,
    config: FmdpConfig,
    seed: int = 0,
) -> np.ndarray:
    """D(xi) for every demonstration xi of this demonstrator: (N,)."""
    rolled, target, mask = rollout_all(policy, make_imitator, demos, config, seed)
    return discounted_distance(rolled, target, config.gamma_f, config.metric, mask)
