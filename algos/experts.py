"""Experts that produce demonstrations: a scripted waypoint follower for the point-mass world.

The scripted expert knows its own dynamics (rotation and gain of the actions), so every
demonstrator is an expert for its own body, as in the paper: their demonstrations differ only
because their dynamics differ.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from algos.demonstrations import DemonstrationSet, rollout
from envs.pointmass import STEP_LENGTH

SWITCH_RADIUS = 0.05
"""Distance at which the expert turns to its next waypoint (small, so no corner is cut)."""


class WaypointExpert:
    """Heads to each waypoint in turn at full speed; adds Gaussian action noise for diversity."""

    def __init__(self, env: Any, route: Sequence[Sequence[float]], noise: float, seed: int) -> None:
        base = env.unwrapped
        self.route = [np.asarray(p, dtype=np.float64) for p in route]
        self.noise = noise
        self.rng = np.random.default_rng(seed)
        self.step_length = STEP_LENGTH * base.action_gain
        c, s = np.cos(base.action_rotation), np.sin(base.action_rotation)
        self.inverse = np.array([[c, s], [-s, c]]) / (STEP_LENGTH * base.action_gain)
        self.target = 0

    def reset(self) -> None:
        self.target = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        pos = obs[:2]
        while self.target < len(self.route) - 1 and np.linalg.norm(self.route[self.target] - pos) < SWITCH_RADIUS:
            self.target += 1
        delta = self.route[self.target] - pos
        dist = float(np.linalg.norm(delta))
        if dist > self.step_length:
            delta *= self.step_length / dist
        action = self.inverse @ delta + self.noise * self.rng.standard_normal(2)
        return np.clip(action, -1.0, 1.0)


def scripted_demonstrations(
    env: Any,
    setting: str,
    demonstrator: str,
    route: Sequence[Sequence[float]],
    count: int,
    seed: int,
    noise: float = 0.1,
    progress: Callable[[int], None] | None = None,
) -> DemonstrationSet:
    """``count`` demonstrations of the waypoint expert in ``env``, episode i seeded ``seed + i``."""
    expert = WaypointExpert(env, route, noise, seed)
    trajectories = []
    for i in range(count):
        expert.reset()
        trajectories.append(rollout(env, expert, seed=seed + i))
        if progress:
            progress(1)
    return DemonstrationSet(setting, demonstrator, env.spec.id, tuple(trajectories), seed)
