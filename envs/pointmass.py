"""A 2-D point that must reach a goal behind a wall: the fast test world of the project.

The point moves with first-order kinematics, so its position is the full physics state and the
observation is exactly that state. Dynamics parameters a setting can change:

- ``action_rotation``: the action is rotated by this angle (radians) before it moves the point;
- ``action_gain``: the action is scaled by this gain (a weaker or stronger motor); the scaled
  action is NOT clipped again, so a gain above 1 makes steps the imitator cannot take;
- ``wall``: whether the wall between start and goal blocks the point (``False``: a point that
  passes where the imitator is blocked);
- ``noise``: standard deviation of a Gaussian displacement added to every step, drawn from the
  env's seeded generator (stochastic dynamics, for the f-MDP's K sampled rollouts).

True reward: the progress made towards a goal far behind the wall, ||p_t - g|| - ||p_{t+1} - g||,
so the return is how much closer to the goal the point ends (like the forward reward of the
MuJoCo locomotion tasks). Only a demonstrator faster than the imitator reaches the goal within the
horizon; the imitator's best return comes from going around the wall at full speed. Episodes have
a fixed horizon and never terminate early, which keeps demonstrations, f-MDP episodes and
evaluation episodes aligned.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

ARENA_LOW = np.array([-2.0, -0.5])
ARENA_HIGH = np.array([2.0, 16.0])
START = np.array([0.0, 0.0])
START_NOISE = 0.2
GOAL = np.array([0.0, 15.0])
WALL_Y = 1.0
WALL_HALF_WIDTH = 1.0
STEP_LENGTH = 0.1
HORIZON = 50


class PointMassEnv(gym.Env):
    """Point mass reaching a goal; ``set_state`` puts it onto any stored physics state.

    obs: (2,) position; action: (2,) in [-1, 1]^2; physics state: (2,) position.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        action_rotation: float = 0.0,
        action_gain: float = 1.0,
        wall: bool = True,
        horizon: int = HORIZON,
        noise: float = 0.0,
    ) -> None:
        if action_gain <= 0:
            raise ValueError(f"action_gain must be > 0, got {action_gain}")
        if noise < 0:
            raise ValueError(f"noise must be >= 0, got {noise}")
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.action_rotation = float(action_rotation)
        self.action_gain = float(action_gain)
        self.wall = bool(wall)
        self.horizon = int(horizon)
        self.noise = float(noise)
        c, s = np.cos(self.action_rotation), np.sin(self.action_rotation)
        self._rotation = np.array([[c, -s], [s, c]])
        self.observation_space = spaces.Box(ARENA_LOW, ARENA_HIGH, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._pos = START.copy()
        self._t = 0

    # physics -------------------------------------------------------------------------------
    def motion(self, action: np.ndarray) -> np.ndarray:
        """Displacement the unobstructed point makes for ``action``: (2,)."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return STEP_LENGTH * self.action_gain * (self._rotation @ a)

    def _move(self, pos: np.ndarray, delta: np.ndarray) -> np.ndarray:
        new = pos + delta
        if self.wall and (pos[1] - WALL_Y) * (new[1] - WALL_Y) <= 0 and pos[1] != new[1]:
            # Where the segment crosses the wall's line; blocked there, the point slides along x.
            frac = (WALL_Y - pos[1]) / (new[1] - pos[1])
            x_cross = pos[0] + frac * delta[0]
            if abs(x_cross) <= WALL_HALF_WIDTH:
                side = -1.0 if pos[1] < WALL_Y else 1.0
                new = np.array([new[0], WALL_Y + side * 1e-3])
        return np.clip(new, ARENA_LOW, ARENA_HIGH)

    def get_state(self) -> np.ndarray:
        """Full physics state: (2,) position."""
        return self._pos.copy()

    def set_state(self, state: np.ndarray) -> np.ndarray:
        """Put the point onto ``state`` (2,) and return the observation there."""
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (2,):
            raise ValueError(f"point-mass state must have shape (2,), got {state.shape}")
        self._pos = state.copy()
        return self._obs()

    def _obs(self) -> np.ndarray:
        return self._pos.copy()

    # gymnasium API -------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._t = 0
        self._pos = START + self.np_random.uniform(-START_NOISE, START_NOISE, size=2)
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        before = np.linalg.norm(self._pos - GOAL)
        delta = self.motion(action)
        if self.noise > 0:
            delta = delta + self.np_random.normal(0.0, self.noise, size=2)
        self._pos = self._move(self._pos, delta)
        self._t += 1
        reward = float(before - np.linalg.norm(self._pos - GOAL))
        return self._obs(), reward, False, self._t >= self.horizon, {}
