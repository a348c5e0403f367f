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
    defaults: Mapping[str, Any] = field(default_factory=dict)
    """Trial options that suit this setting's scale (budgets; the point mass's stage 2), over the
    paper's defaults: every method gets them."""
    label_free: Mapping[str, Any] = field(default_factory=dict)
    """Stage-1 options of the method ``ours`` over the paper's, chosen on seeds 0-4 by a rule that
    reads no feasibility label (the positive control: benchmarks/positive_control.py), for
    evaluation on seeds 100 and up and on other demonstration draws. Empty: the rule kept the
    paper's options, or has not been run on this setting; ``ours`` is then ``ours-paper``."""
    tuned: Mapping[str, Any] = field(default_factory=dict)
    """Stage-1 options chosen by looking at whether the demonstrators labelled feasible came out on
    top (the ranking benchmark, on the seeds and demonstrations that then report): only the method
    ``ours-tuned`` gets them, over ``defaults``. An upper bound that used the labels, never ours."""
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
            "label_free": {k: dict(v) for k, v in self.label_free.items()},
            "tuned": {k: dict(v) for k, v in self.tuned.items()},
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
    # Budgets fit the 2-core demo. Stage 2 is the paper's backbone with running observation
    # normalisation, which kept the oracle's final return stable over seeds 0-4 (BENCHMARKS.md,
    # "The point mass"). ours: gamma_f 0.99, which the positive-control rule chose over the paper's
    # 0.9 on seeds 0-4 without reading a label (benchmarks/positive_control.py; BENCHMARKS.md, "Stage 1
    # without labels"). ours-tuned: the same gamma_f 0.99, first chosen because with 0.9 the
    # first ten steps, where the ghost (infeasible) and the imitator still move alike, dominate D.
    label_free=MappingProxyType({"fmdp": {"gamma_f": 0.99}}),
    tuned=MappingProxyType({"fmdp": {"gamma_f": 0.99}}),
    defaults=MappingProxyType(
        {
            "fmdp": {"steps": 30_000, "batch_steps": 1_000, "n_envs": 4},
            "gaifo": {
                "steps": 150_000,
                "batch_steps": 2_000,
                "n_envs": 4,
                "disc_updates": 10,
                "log_std_init": -1.0,
                "normalize": True,
                "eval_every": 5,
                "eval_episodes": 10,
            },
        }
    ),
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
    tuned: dict[str, dict[str, object]] | None = None,
    label_free: dict[str, dict[str, object]] | None = None,
) -> Setting:
    """Demonstrators i..iv in the order of appendix Table 1: i and ii nearest the imitator.
    ``tuned``: this setting's label-chosen stage-1 options per section (``fmdp``, ``weights``),
    for ``ours-tuned``; ``label_free``: those the positive-control rule chose, for ``ours``."""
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
        defaults=MUJOCO_DEFAULTS,
        tuned=MappingProxyType(dict(tuned or {})),
        label_free=MappingProxyType(dict(label_free or {})),
    )


MUJOCO_DEFAULTS = MappingProxyType(
    {
        # A fifth of the paper's 5e5 f-MDP steps (what fits 2 cores), so 2000 steps per TRPO
        # update instead of 15000: 50 updates; 15000 would leave 6 and the ranking fails
        # (BENCHMARKS.md). Everything else is the paper's (gamma_f 0.9, initial-state conditioning);
        # each setting's label-chosen stage-1 options are its ``tuned`` ones (ours-tuned only).
        "fmdp": {"steps": 100_000, "batch_steps": 2_000, "n_envs": 4},
        "gaifo": {"steps": 1_000_000, "n_envs": 4},
    }
)
"""Trial options of the MuJoCo settings over the paper's defaults: local-scale budgets."""


_POSITIONS_ONLY: dict[str, dict[str, object]] = {"fmdp": {"velocities": "ignore"}, "weights": {"sigma": "adaptive"}}
"""f_dis over qpos alone where the changed parameter limits positions (joint range, a motor's
gear): with the velocities counted, D on Swimmer and HalfCheetah follows how fast a demonstration
moves, and the ranking fails in every seed; without them it held in every seed (BENCHMARKS.md;
Swimmer, after its feasible demonstrations were rebuilt from faster experts, 1 of 3 from s^d_0
alone and 3 of 3 with _ALONG_THE_GAIT's windows).
Friction (Walker2d) shows in velocities (slip), so there the full state stays. Hopper (gravity)
compares positions only since its gravity15 demonstrator was rebuilt from an expert that hops: over
the full state that fast hop was the hardest of the four to track (D 6.6-7.5 against 4.0-5.0 for
gravity 2 and 1, 0 of 3 seeds); over positions, where a gravity shows in how high and how long the
body flies, 3 of 3 (D 0.13-0.14 against 0.25-0.36). Chosen on the ranking benchmark itself.
Without the velocities D is ~10x smaller, and the paper's sigma 5 (set for full-state D) leaves
82-88% of p_w on the infeasible demonstrators, which have 10-20x the trajectories; the adaptive
sigma (the robot code's rule) puts 98-99% on the feasible ones (BENCHMARKS.md, p_w table)."""

_ALONG_THE_GAIT: dict[str, dict[str, object]] = {"fmdp": {"windows": 8}}
"""Walker2d second (imitator friction 0.9) and Swimmer score 8 windows along each demonstration
instead of its first 66 steps only, its start from rest. Walker2d second: from s^d_0 alone the
ranking failed in 3 of 3 seeds, the slow high-friction gaits being the easiest to track; with 8
windows it held in 3 of 3, those gaits' mid-stride states out of the imitator's reach (D 168-182
against 62-94). Swimmer (with positions only): 1 of 3 -> 3 of 3, the default demonstrator's wide
mid-stroke back-joint swings out of the imitator's +-10 deg (D 12-13 against 1-4.5). Walker2d first
keeps s^d_0: windows made it worse (0 of 3, the smooth friction0.7 gait the easiest to track on a
grippy floor). Chosen on the ranking benchmark itself (BENCHMARKS.md, "Windows")."""

_TIME_RELATIVE: dict[str, dict[str, object]] = {
    "fmdp": {"conditioning": "time"},
    "weights": {"distance": "relative", "sigma": "adaptive"},
}
"""Walker2d first (imitator friction 24.9) conditions the f-MDP policy on t/T and weighs D / E (E how
far a demonstration moves over D's horizon) with the adaptive sigma. No option measured ranks both
high-friction demonstrators above both low-friction ones in every seed here: the paper's options
2 of 5 seeds, s^d_{t+1} 1 of 3, positions only and windows 0 of 3, this one 3 of 5 (the misses
narrow). What it does is put what Stage 2 imitates on the feasible pair: 88-100% of p_w on
friction 19.9 and 9.9 in each of seeds 0-4, where the paper's options, under which the smooth and
slow friction0.7 gait is often the easiest to track, give 49% (sigma 5) on seeds 0-2 and 0% on
seeds 3 and 4. Stage 2 with it: BENCHMARKS.md, "Stage 2 on Walker2d first again". Chosen on the
ranking benchmark itself (BENCHMARKS.md, "Walker2d first: t/T conditioning and D / E")."""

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
        tuned={
            "fmdp": {**_POSITIONS_ONLY["fmdp"], **_ALONG_THE_GAIT["fmdp"]},
            "weights": _POSITIONS_ONLY["weights"],
        },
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
        tuned=_TIME_RELATIVE,
        # the positive-control rule's choice between the paper's options and these, seeds 0-4
        # (benchmarks/positive_control.py; BENCHMARKS.md, "Stage 1 without labels")
        label_free=_TIME_RELATIVE,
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
        tuned=_ALONG_THE_GAIT,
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
        tuned=_POSITIONS_ONLY,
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
        tuned=_POSITIONS_ONLY,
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
        tuned=_POSITIONS_ONLY,
        # the positive-control rule's choice between the paper's options and these, seeds 0-4
        # (benchmarks/positive_control.py; BENCHMARKS.md, "Stage 1 without labels")
        label_free=_POSITIONS_ONLY,
    ),
)

SETTINGS: dict[str, Setting] = {s.name: s for s in (POINTMASS, *MUJOCO_SETTINGS)}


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
