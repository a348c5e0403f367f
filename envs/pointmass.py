"""A 2-D point that must get round a pocket on its way to a far goal: the fast test world.

The point moves with first-order kinematics, so its position is the full physics state and the
observation is exactly that state. Between the start and the goal stands a pocket: three walls
open towards the start (a ceiling at y = 2 and two sides down to y = 0.5, |x| <= 1). A point that
heads straight for the goal enters the pocket and is stopped by its ceiling; the way out is back
down, so the only good route is round a side. Dynamics parameters a setting can change:

- ``action_rotation``: the action is rotated by this angle (radians) before it moves the point;
- ``action_gain``: the action is scaled by this gain (a weaker or stronger motor); the scaled
  action is NOT clipped again, so a gain above 1 makes steps the imitator cannot take;
- ``wall``: whether the pocket's walls block the point (``False``: a body that passes where the
  imitator is blocked);
- ``noise``: standard deviation of a Gaussian displacement added to every step, drawn from the
  env's seeded generator (stochastic dynamics, for the f-MDP's K sampled rollouts).

A step moves along x, then along y; a component that would cross a wall stops just short of
it, while the other goes on, so a blocked point slides along the wall. True reward: the progress made towards the goal,
||p_t - g|| - ||p_{t+1} - g||, so the return is how much closer to the goal the point ends (like
the forward reward of the MuJoCo locomotion tasks); ``best_route`` and ``ceiling_return`` give the
best the imitator can do. Episodes have a fixed horizon and never terminate early, which keeps
demonstrations, f-MDP episodes and evaluation episodes aligned.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

ARENA_LOW = np.array([-4.0, -1.0])
ARENA_HIGH = np.array([4.0, 16.0])
START = np.array([0.0, 0.0])
START_NOISE = 0.2
GOAL = np.array([0.0, 15.0])
POCKET_HALF_WIDTH = 1.0
POCKET_MOUTH_Y = 0.5
POCKET_TOP_Y = 2.0
VERTICAL_WALLS = ((-POCKET_HALF_WIDTH, POCKET_MOUTH_Y, POCKET_TOP_Y), (POCKET_HALF_WIDTH, POCKET_MOUTH_Y, POCKET_TOP_Y))
"""The pocket's sides as (x, y_low, y_high)."""
HORIZONTAL_WALLS = ((POCKET_TOP_Y, -POCKET_HALF_WIDTH, POCKET_HALF_WIDTH),)
"""The pocket's ceiling as (y, x_low, x_high)."""
WALL_GAP = 1e-3
"""How far short of a wall a blocked point stops."""
STEP_LENGTH = 0.1
HORIZON = 50
CORNER_CLEARANCE = 0.05
"""How far outside the pocket's corners ``best_route`` passes."""


def best_route(side: float = 1.0) -> tuple[tuple[float, float], ...]:
    """Waypoints of the shortest way round the pocket (``side`` +1: right, -1: left): past its
    mouth corner, up its side to past its top corner, then to the goal."""
    x = side * (POCKET_HALF_WIDTH + CORNER_CLEARANCE)
    return ((x, POCKET_MOUTH_Y - CORNER_CLEARANCE), (x, POCKET_TOP_Y + CORNER_CLEARANCE), tuple(GOAL))


def _blocked(start: float, end: float, across: float, walls: tuple[tuple[float, float, float], ...]) -> float:
    """Where a motion from ``start`` to ``end`` along one axis ends, at ``across`` on the other
    axis, given walls (position, low, high) perpendicular to it: short of the first wall crossed."""
    for pos, low, high in sorted(walls, key=lambda w: abs(w[0] - start)):
        if low <= across <= high and min(start, end) <= pos <= max(start, end) and start != pos:
            return pos - WALL_GAP if start < pos else pos + WALL_GAP
    return end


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

    # a scripted expert's handles (algos.experts.WaypointExpert) ------------------------------
    waypoint_radius = 0.05
    """Distance at which a waypoint counts as reached (small, so no corner is cut)."""

    @property
    def waypoint_step(self) -> float:
        """The largest displacement of one step."""
        return STEP_LENGTH * self.action_gain

    def waypoint_position(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(obs[:2])

    def waypoint_action(self, delta: np.ndarray) -> np.ndarray:
        """The action that moves the point by ``delta`` (at most ``waypoint_step``) in free space."""
        c, s = np.cos(self.action_rotation), np.sin(self.action_rotation)
        return (np.array([[c, s], [-s, c]]) / (STEP_LENGTH * self.action_gain)) @ delta

    # physics -------------------------------------------------------------------------------
    def motion(self, action: np.ndarray) -> np.ndarray:
        """Displacement the unobstructed point makes for ``action``: (2,)."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return STEP_LENGTH * self.action_gain * (self._rotation @ a)

    def _move(self, pos: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """The step along x, then along y, each stopped short of a wall it would cross: the
        blocked component is lost, the other goes on (the point slides along the wall)."""
        new = pos + delta
        if self.wall:
            x = _blocked(pos[0], new[0], pos[1], VERTICAL_WALLS)
            y = _blocked(pos[1], new[1], x, HORIZONTAL_WALLS)
            new = np.array([x, y])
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
