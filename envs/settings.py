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

from envs.panda import BESIDE, MAX_STEPS, OVER
from envs.pointmass import GOAL, best_route

NAMESPACE = "feas"


@dataclass(frozen=True)
class Variant:
    """One dynamics variant of a base environment."""

    name: str
    entry_point: str
    kwargs: Mapping[str, Any]
    params: Mapping[str, Any]
    """The changed dynamics parameters, for people (``harness settings``)."""
    max_episode_steps: int | None = None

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
    """How the imitator's own expert behaves (scripted: the planner's route); its return is the
    ceiling of every stage-2 result (``algos.experts.imitator_ceiling``)."""
    paper_demo_return: float | None = None
    """Expected return of the demonstrations in the paper (appendix Table 4), for comparison."""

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
            "imitator": {"gym_id": self.imitator.gym_id, **dict(self.imitator.params)},
            "demonstrators": [
                {
                    "name": d.name,
                    "gym_id": d.variant.gym_id,
                    "count": d.count,
                    "feasible": d.feasible,
                    **dict(d.variant.params),
                }
                for d in self.demonstrators
            ],
        }


_POINTMASS = "envs.pointmass:PointMassEnv"
_ROUND_RIGHT = {"route": ((1.5, 0.3), (1.5, 2.3), tuple(GOAL))}
_STRAIGHT = {"route": (tuple(GOAL),)}
_WIDE_LEFT = {"route": ((-2.5, 0.3), (-2.5, 2.5), tuple(GOAL))}


def _pm(name: str, **kwargs: Any) -> Variant:
    return Variant(
        f"PointMass-{name}", _POINTMASS, MappingProxyType({**kwargs, "horizon": 50}), MappingProxyType(kwargs)
    )


# The imitator is blocked by the pocket and moves at most one step length. Demonstrators i and ii
# act differently (rotated actions, a weaker motor) but their state transitions are reachable by
# the imitator, and they take the good route, round the pocket's right side. iii (a 3x stronger
# motor) swings wide round the left, which at its speed still ends far ahead of the imitator; iv
# passes through the walls and goes straight, which leads the imitator into the pocket. Both make
# transitions the imitator cannot, and their routes are bad for it. As in the paper, the feasible
# demonstrators are scarce and the infeasible plentiful.
POINTMASS = Setting(
    name="pointmass",
    env="PointMass",
    imitator=_pm("imitator", action_rotation=0.0, action_gain=1.0, wall=True),
    demonstrators=(
        Demonstrator("rotated", _pm("rotated", action_rotation=math.pi / 2), 10, True, _ROUND_RIGHT),
        Demonstrator("weak", _pm("weak", action_gain=0.7), 10, True, _ROUND_RIGHT),
        Demonstrator("fast", _pm("fast", action_gain=3.0), 100, False, _WIDE_LEFT),
        Demonstrator("ghost", _pm("ghost", wall=False), 100, False, _STRAIGHT),
    ),
    horizon=50,
    imitator_expert={"route": best_route(+1.0)},
)

_MJ = "envs.mujoco:make_variant"
_MJ_BASES = {
    "Swimmer": "gymnasium.envs.mujoco.swimmer_v5:SwimmerEnv",
    "Walker2d": "gymnasium.envs.mujoco.walker2d_v5:Walker2dEnv",
    "HalfCheetah": "gymnasium.envs.mujoco.half_cheetah_v5:HalfCheetahEnv",
    "Hopper": "gymnasium.envs.mujoco.hopper_v5:HopperEnv",
}
_FEET = ("foot_geom", "foot_left_geom")
_FRONT = ("fthigh", "fshin", "ffoot")
_BACK = ("bthigh", "bshin", "bfoot")


def _mj(env: str, label: str, changes: tuple[tuple[str, tuple[str, ...], float], ...], **params: Any) -> Variant:
    kwargs = {"base": _MJ_BASES[env], "changes": changes}
    return Variant(f"{env}-{label}", _MJ, MappingProxyType(kwargs), MappingProxyType(params), 1000)


def _swimmer(back: float, front: float = 100.0) -> Variant:
    changes = (("joint_range", ("motor2_rot",), back), ("joint_range", ("motor1_rot",), front))
    label = f"rot3_{back:g}" if front == 100.0 else f"rot2_{front:g}"
    return _mj("Swimmer", label, changes, rot3_range_deg=back, rot2_range_deg=front)


def _walker(friction: float) -> Variant:
    return _mj("Walker2d", f"friction{friction:g}", (("friction", _FEET, friction),), foot_friction=friction)


def _cheetah(leg: str, scale: float) -> Variant:
    joints = _FRONT if leg == "front" else _BACK
    return _mj("HalfCheetah", f"{leg}{scale:g}", (("gear_scale", joints, scale),), **{f"{leg}_gear_scale": scale})


def _hopper(g: float) -> Variant:
    return _mj("Hopper", f"gravity{g:g}", (("gravity", (), g),), gravity=g)


def _mujoco_setting(
    name: str,
    env: str,
    imitator: Variant,
    rows: list[tuple[str, Variant, int]],
    paper_return: float,
) -> Setting:
    """Demonstrators i..iv in the order of appendix Table 1: i and ii nearest the imitator."""
    demonstrators = tuple(
        Demonstrator(label, variant, count, feasible=k < 2) for k, (label, variant, count) in enumerate(rows)
    )
    return Setting(
        name=name,
        env=env,
        imitator=imitator,
        demonstrators=demonstrators,
        horizon=1000,
        paper_demo_return=paper_return,
    )


# PAPER.md's settings table (the paper's code); counts are the full sets, the sweep picks percentages.
MUJOCO_SETTINGS = (
    _mujoco_setting(
        "swimmer",
        "Swimmer",
        _swimmer(10),
        [
            ("rot3_12", _swimmer(12), 50),
            ("rot3_20", _swimmer(20), 50),
            ("default", _swimmer(100), 500),
            ("rot2_10", _swimmer(100, front=10), 500),
        ],
        106.0,
    ),
    _mujoco_setting(
        "walker2d-first",
        "Walker2d",
        _walker(24.9),
        [
            ("friction19.9", _walker(19.9), 50),
            ("friction9.9", _walker(9.9), 50),
            ("friction0.9", _walker(0.9), 500),
            ("friction0.7", _walker(0.7), 500),
        ],
        3098.0,
    ),
    _mujoco_setting(
        "walker2d-second",
        "Walker2d",
        _walker(0.9),
        [
            ("friction0.7", _walker(0.7), 10),
            ("friction1.1", _walker(1.1), 10),
            ("friction19.9", _walker(19.9), 500),
            ("friction29.9", _walker(29.9), 500),
        ],
        3720.0,
    ),
    _mujoco_setting(
        "halfcheetah-first",
        "HalfCheetah",
        _cheetah("front", 0.01),
        [
            ("front0.05", _cheetah("front", 0.05), 25),
            ("front0.5", _cheetah("front", 0.5), 25),
            ("back0.5", _cheetah("back", 0.5), 500),
            ("back0.05", _cheetah("back", 0.05), 500),
        ],
        3229.0,
    ),
    _mujoco_setting(
        "halfcheetah-second",
        "HalfCheetah",
        _cheetah("front", 0.01),
        [
            ("front0.01", _cheetah("front", 0.01), 25),
            ("front0.05", _cheetah("front", 0.05), 25),
            ("back0.05", _cheetah("back", 0.05), 500),
            ("back0.01", _cheetah("back", 0.01), 500),
        ],
        3337.0,
    ),
    _mujoco_setting(
        "hopper",
        "Hopper",
        _hopper(12.0),
        [
            ("gravity15", _hopper(15.0), 50),
            ("gravity9.8", _hopper(9.8), 50),
            ("gravity2", _hopper(2.0), 500),
            ("gravity1", _hopper(1.0), 500),
        ],
        3460.0,
    ),
)


def _panda(dof: int) -> Variant:
    return Variant(
        f"Panda-{dof}dof",
        "envs.panda:PandaEnv",
        MappingProxyType({"dof": dof}),
        MappingProxyType({"dof": dof}),
        MAX_STEPS,
    )


# The paper's robot experiment (appendix C.2): the imitator is the Panda with joints 1, 3, 5 and 7
# locked, moving in the vertical x-z plane; the 3-DoF demonstrator is that arm, going over the
# obstacle (feasible), the 7-DoF one the whole arm, going beside it out of the plane (infeasible).
PANDA = Setting(
    name="panda",
    env="Panda",
    imitator=_panda(3),
    demonstrators=(
        Demonstrator("3dof", _panda(3), 5, True, {"route": OVER}),
        Demonstrator("7dof", _panda(7), 43, False, {"route": BESIDE}),
    ),
    horizon=MAX_STEPS,
    imitator_expert={"route": OVER},
    paper_demo_return=1823.0,
)

SETTINGS: dict[str, Setting] = {s.name: s for s in (POINTMASS, *MUJOCO_SETTINGS, PANDA)}


def variants() -> dict[str, Variant]:
    """Every distinct dynamics variant of every setting, by name (one expert each)."""
    out: dict[str, Variant] = {}
    for setting in SETTINGS.values():
        for v in (setting.imitator, *(d.variant for d in setting.demonstrators)):
            out.setdefault(v.name, v)
    return out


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
    for v in variants().values():
        if v.gym_id not in gym.registry:
            gym.register(
                v.gym_id,
                entry_point=v.entry_point,
                kwargs=dict(v.kwargs),
                max_episode_steps=v.max_episode_steps,
                disable_env_checker=True,
            )
    _registered = True
