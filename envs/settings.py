"""Settings of the paper: one imitator and its demonstrators, each a row of data.

A setting names a base environment, the imitator's dynamics parameters and, per demonstrator,
its dynamics parameters, how many demonstrations it gives and whether the imitator can
reproduce its state transitions (the label the ``oracle`` baseline uses). Every variant is
registered with gymnasium under the ``feas`` namespace, so ``gym.make(variant.gym_id)`` works.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import gymnasium as gym

NAMESPACE = "feas"


@dataclass(frozen=True)
class Variant:
    """One dynamics variant of a base environment."""

    name: str
    entry_point: str
    kwargs: Mapping[str, Any]

    @property
    def gym_id(self) -> str:
        return f"{NAMESPACE}/{self.name}-v0"

    def make(self, **overrides: Any) -> gym.Env:
        register_all()
        return gym.make(self.gym_id, **overrides)


@dataclass(frozen=True)
class Demonstrator:
    """A demonstrator: its dynamics, its demonstration count and its feasibility label."""

    name: str
    variant: Variant
    count: int
    feasible: bool
    expert: Mapping[str, Any] = field(default_factory=dict)
    """How the project's own expert for this dynamics behaves (for scripted experts: a route)."""


@dataclass(frozen=True)
class Setting:
    name: str
    env: str
    imitator: Variant
    demonstrators: tuple[Demonstrator, ...]
    horizon: int
    imitator_expert: Mapping[str, Any] = field(default_factory=dict)
    defaults: Mapping[str, Any] = field(default_factory=dict)
    """Trial options that suit this setting's scale (budgets, gamma_f), over the paper's defaults."""

    def demonstrator(self, name: str) -> Demonstrator:
        for d in self.demonstrators:
            if d.name == name:
                return d
        raise KeyError(f"setting {self.name!r} has no demonstrator {name!r}")

    def describe(self) -> dict[str, Any]:
        """The JSON form of ``harness settings --json``."""
        return {
            "name": self.name,
            "env": self.env,
            "horizon": self.horizon,
            "imitator": {"gym_id": self.imitator.gym_id, **dict(self.imitator.kwargs)},
            "demonstrators": [
                {
                    "name": d.name,
                    "gym_id": d.variant.gym_id,
                    "count": d.count,
                    "feasible": d.feasible,
                    **dict(d.variant.kwargs),
                }
                for d in self.demonstrators
            ],
        }


_POINTMASS = "envs.pointmass:PointMassEnv"
_RIGHT = {"route": ((1.25, 1.0), (0.0, 15.0))}
_LEFT = {"route": ((-1.25, 1.0), (0.0, 15.0))}
_DIRECT = {"route": ((0.0, 15.0),)}


def _pm(name: str, **kwargs: Any) -> Variant:
    return Variant(f"PointMass-{name}", _POINTMASS, MappingProxyType(kwargs))


# The imitator is blocked by the wall and moves at most one step length. Demonstrators i and ii
# act differently (rotated actions, a weaker motor) but their state transitions are reachable by
# the imitator; iii (a 3x stronger motor) and iv (passes through the wall) make transitions it
# cannot. As in the paper, the feasible demonstrators are scarce and the infeasible plentiful.
POINTMASS = Setting(
    name="pointmass",
    env="PointMass",
    imitator=_pm("imitator", action_rotation=0.0, action_gain=1.0, wall=True),
    demonstrators=(
        Demonstrator("rotated", _pm("rotated", action_rotation=math.pi / 2), 10, True, _RIGHT),
        Demonstrator("weak", _pm("weak", action_gain=0.7), 10, True, _LEFT),
        Demonstrator("fast", _pm("fast", action_gain=3.0), 50, False, _RIGHT),
        Demonstrator("ghost", _pm("ghost", wall=False), 50, False, _DIRECT),
    ),
    horizon=50,
    imitator_expert=_RIGHT,
    # gamma_f 0.99 as the paper's code uses for Swimmer: with 0.9 the first ten steps, where the
    # ghost and the imitator still move alike, dominate D. Budgets fit the 2-core demo.
    defaults=MappingProxyType(
        {
            "fmdp": {"gamma_f": 0.99, "steps": 30_000, "batch_steps": 1_000, "n_envs": 4},
            "gaifo": {
                "steps": 150_000,
                "batch_steps": 2_000,
                "n_envs": 4,
                "disc_updates": 10,
                "log_std_init": -1.0,
                "eval_every": 5,
                "eval_episodes": 5,
            },
        }
    ),
)

SETTINGS: dict[str, Setting] = {s.name: s for s in (POINTMASS,)}


def get_setting(name: str) -> Setting:
    try:
        return SETTINGS[name]
    except KeyError:
        known = ", ".join(sorted(SETTINGS))
        raise KeyError(f"unknown setting {name!r} (known: {known})") from None


_registered = False


def register_all() -> None:
    """Register every variant of every setting with gymnasium (idempotent)."""
    global _registered
    if _registered:
        return
    for setting in SETTINGS.values():
        variants = [setting.imitator, *(d.variant for d in setting.demonstrators)]
        for v in variants:
            if v.gym_id not in gym.registry:
                gym.register(
                    v.gym_id,
                    entry_point=v.entry_point,
                    kwargs={**dict(v.kwargs), "horizon": setting.horizon},
                    max_episode_steps=None,
                    disable_env_checker=True,
                )
    _registered = True
