"""Each setting's trial options over the paper's defaults, as typed fragments, each with its reason
and the benchmark behind it (envs/ holds the dynamics only).

Three fragments per setting, merged in this order under what the user gives:

- ``budget``: what every method of the setting gets (budgets that fit its scale, and how a
  baseline's replay fits the setting's episodes);
- ``label_free``: the stage-1 options of ``ours``, chosen by the positive-control rule on seeds 0-4
  without reading a feasibility label (benchmarks/positive_control.py); empty where the rule kept
  the paper's options or has not been run, and ``ours`` is then ``ours-paper``;
- ``tuned``: the stage-1 options of ``ours-tuned``, chosen by whether the demonstrators labelled
  feasible came out on top: an upper bound that used the labels, never reported as ours.

A fragment names only the fields it sets; each section is validated against its stage's schema
(algos.config) when this module is imported, so a misspelt or out-of-range option fails here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ConfigDict, model_validator

from algos.config import DccConfig, FmdpConfig, GaifoConfig, GoalVaeConfig, IdFeasConfig, SailConfig, WeightConfig

_SECTIONS: dict[str, type[BaseModel]] = {
    "fmdp": FmdpConfig,
    "weights": WeightConfig,
    "gaifo": GaifoConfig,
    "goal_vae": GoalVaeConfig,
    "sail": SailConfig,
    "dcc": DccConfig,
    "id_feas": IdFeasConfig,
}


class Fragment(BaseModel):
    """Some trial options, with why they were chosen."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    reason: str
    """One line: why these values."""
    evidence: str = ""
    """Where the measurement behind them is (a BENCHMARKS.md section, a results file)."""
    fmdp: dict[str, Any] = {}
    weights: dict[str, Any] = {}
    gaifo: dict[str, Any] = {}
    goal_vae: dict[str, Any] = {}
    sail: dict[str, Any] = {}
    dcc: dict[str, Any] = {}
    id_feas: dict[str, Any] = {}

    @model_validator(mode="after")
    def _sections_validate(self) -> Fragment:
        for name, schema in _SECTIONS.items():
            schema.model_validate(getattr(self, name))  # raises on an unknown field or a bad value
        return self

    def options(self) -> dict[str, dict[str, Any]]:
        """The sections it sets, as a raw trial config to merge."""
        return {name: dict(getattr(self, name)) for name in _SECTIONS if getattr(self, name)}


PAPER = Fragment(reason="the paper's options")


@dataclass(frozen=True)
class SettingOptions:
    budget: Fragment
    label_free: Fragment = PAPER
    tuned: Fragment = PAPER

    def __post_init__(self) -> None:
        for kind in ("label_free", "tuned"):
            if any(getattr(getattr(self, kind), other) for other in ("gaifo", "goal_vae", "sail", "dcc", "id_feas")):
                raise ValueError(f"{kind} options are stage 1's: they set no stage-2 or baseline field")


_MUJOCO_BUDGET = Fragment(
    reason="a fifth of the paper's 5e5 f-MDP steps (2000 per TRPO update: 50 updates) and 1e6 GAIfO steps, "
    "what 2 cores afford; SAIL's 1e6 steps with 5 epochs of pretraining and cloning over the demonstrations "
    "(its code's 400 and 150 over a million states would take a day here) and critic batches of 4096 "
    "(not measured)",
    evidence="BENCHMARKS.md, How ours-tuned's options were chosen (15000 steps per update leave 6 updates and the ranking fails)",
    fmdp={"steps": 100_000, "batch_steps": 2_000, "n_envs": 4},
    gaifo={"steps": 1_000_000, "n_envs": 4},
    sail={"pretrain_epochs": 5, "lr_halving_every": 2, "bc_warmup_epochs": 5, "prior_epochs": 5, "critic_batch": 4096},
)


def _rule_chose(fragment: Fragment, setting: str) -> Fragment:
    """``fragment`` as what the positive-control rule chose on ``setting`` (its evidence: the rule's
    results file)."""
    evidence = f"BENCHMARKS.md, Stage 1 without labels: the positive control; results/positive-control/{setting}.json"
    return fragment.model_copy(update={"evidence": evidence})


_POSITIONS_ONLY = Fragment(
    reason="f_dis over the joint positions where the changed parameter limits positions (a joint range, "
    "a gear, gravity), and the adaptive sigma for the smaller D",
    evidence="BENCHMARKS.md, How ours-tuned's options were chosen: positions only (chosen with the labels)",
    fmdp={"velocities": "ignore"},
    weights={"sigma": "adaptive"},
)

_ALONG_THE_GAIT = Fragment(
    reason="score 8 windows along each demonstration, not only its start from rest, where gaits differ mid-stride",
    evidence="BENCHMARKS.md, How ours-tuned's options were chosen: 8 windows (chosen with the labels)",
    fmdp={"windows": 8},
)

_TIME_RELATIVE = Fragment(
    reason="condition the f-MDP on t/T and weigh D / E with the adaptive sigma, which puts p_w on the "
    "high-friction pair",
    evidence="BENCHMARKS.md, How ours-tuned's options were chosen: t/T conditioning with D / E (chosen with the labels)",
    fmdp={"conditioning": "time"},
    weights={"distance": "relative", "sigma": "adaptive"},
)

OPTIONS: dict[str, SettingOptions] = {
    "pointmass": SettingOptions(
        budget=Fragment(
            reason="the 2-core demo's budgets; stage 2 the paper's backbone with running observation "
            "normalisation, which kept the oracle's final return stable over seeds 0-4; the goal VAE "
            "(not measured here) predicts 5 steps ahead, a tenth of the 50-step episode; SAIL at GAIfO's "
            "150k steps with shorter pretraining (not measured)",
            evidence="BENCHMARKS.md, The point mass",
            fmdp={"steps": 30_000, "batch_steps": 1_000, "n_envs": 4},
            gaifo={
                "steps": 150_000,
                "batch_steps": 2_000,
                "n_envs": 4,
                "disc_updates": 10,
                "log_std_init": -1.0,
                "normalize": True,
                "eval_every": 5,
                "eval_episodes": 10,
            },
            goal_vae={"horizon": 5, "pairs_per_demonstration": 200, "iterations": 50, "eval_every": 5},
            sail={
                "steps": 150_000,
                "warmup_steps": 10_000,
                "pretrain_epochs": 50,
                "lr_halving_every": 20,
                "bc_warmup_epochs": 10,
                "prior_epochs": 30,
                "critic_batch": 4096,
            },
        ),
        label_free=Fragment(
            reason="gamma_f 0.99: the positive-control rule's choice over the paper's 0.9",
            evidence="BENCHMARKS.md, Stage 1 without labels: the positive control; "
            "results/positive-control/pointmass.json",
            fmdp={"gamma_f": 0.99},
        ),
        tuned=Fragment(
            reason="gamma_f 0.99: with 0.9 the first ten steps, where the ghost and the imitator still move "
            "alike, dominate D",
            evidence="BENCHMARKS.md, The point mass (chosen with the labels)",
            fmdp={"gamma_f": 0.99},
        ),
    ),
    "swimmer": SettingOptions(
        _MUJOCO_BUDGET,
        label_free=Fragment(
            reason="positions only with 8 windows and the adaptive sigma, which the positive-control rule chose: "
            "the control first in every seed under them, while under the paper's options rot3_12 is weighed "
            "above it in every seed and default too in 4 of 5",
            evidence="BENCHMARKS.md, Stage 1 without labels: the positive control; "
            "results/positive-control/swimmer-sac-experts.json",
            fmdp={**_POSITIONS_ONLY.fmdp, **_ALONG_THE_GAIT.fmdp},
            weights=_POSITIONS_ONLY.weights,
        ),
        tuned=Fragment(
            reason="positions only with 8 windows: the default demonstrator's wide mid-stroke swings are out "
            "of the imitator's +-10 deg",
            evidence="BENCHMARKS.md, How ours-tuned's options were chosen: 8 windows (chosen with the labels)",
            fmdp={**_POSITIONS_ONLY.fmdp, **_ALONG_THE_GAIT.fmdp},
            weights=_POSITIONS_ONLY.weights,
        ),
    ),
    "walker2d-first": SettingOptions(
        _MUJOCO_BUDGET,
        label_free=_rule_chose(_TIME_RELATIVE, "walker2d-first"),
        tuned=_TIME_RELATIVE,
    ),
    "walker2d-second": SettingOptions(
        _MUJOCO_BUDGET,
        label_free=_rule_chose(_ALONG_THE_GAIT, "walker2d-second"),
        tuned=_ALONG_THE_GAIT,
    ),
    "halfcheetah-first": SettingOptions(
        _MUJOCO_BUDGET,
        label_free=_rule_chose(_POSITIONS_ONLY, "halfcheetah-first"),
        tuned=_POSITIONS_ONLY,
    ),
    "halfcheetah-second": SettingOptions(
        _MUJOCO_BUDGET,
        label_free=_rule_chose(_POSITIONS_ONLY, "halfcheetah-second"),
        tuned=_POSITIONS_ONLY,
    ),
    "hopper": SettingOptions(
        _MUJOCO_BUDGET,
        label_free=_rule_chose(_POSITIONS_ONLY, "hopper"),
        tuned=_POSITIONS_ONLY,
    ),
    "panda": SettingOptions(
        budget=Fragment(
            reason="the paper's f-MDP budget on the arm (about 5e3 steps); GAIfO at a 2-core scale with "
            "running observation normalisation as on the point mass (not yet measured on the arm); the "
            "goal VAE the authors' (its defaults)",
            evidence="BENCHMARKS.md, The robot arm: stage 1 (the f-MDP budget)",
            fmdp={"steps": 5_000, "batch_steps": 500, "n_envs": 4},
            gaifo={"steps": 200_000, "batch_steps": 2_000, "n_envs": 4, "normalize": True, "eval_episodes": 5},
        ),
    ),
}
"""Every setting's fragments, by setting name (a test checks that each setting has its entry)."""


def options_of(setting: str) -> SettingOptions:
    """The setting's fragments; the paper's options with no budget for a setting that has none here."""
    return OPTIONS.get(setting, SettingOptions(PAPER))
