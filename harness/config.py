"""The trial and sweep schema, validated once at the edge (CLI or sweep spec).

A trial is a setting, a method, a seed, a demonstration percentage and the options of each stage
(algos.config). Its defaults are the paper's, overlaid by the setting's own ``defaults`` (budgets
that fit its scale), overlaid by what the user gives.
"""

from __future__ import annotations

import copy
import itertools
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from algos.config import FmdpConfig, GaifoConfig, IdFeasConfig, WeightConfig
from envs import SETTINGS, get_setting
from harness.errors import UsageError, describe_validation_error

Method = Literal["ours", "gail", "oracle", "id_feas", "ral"]
METHODS_NEEDING_FEASIBILITY = {"ours"}


class TrialConfig(BaseModel):
    """Everything that determines one trial."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    setting: str
    method: Method = "ours"
    seed: int = Field(0, ge=0)
    demo_percentage: float = Field(100.0, gt=0, le=100)
    """Percentage of each demonstrator's demonstrations used (subset deterministic by seed)."""
    fmdp: FmdpConfig = FmdpConfig()
    weights: WeightConfig = WeightConfig()
    gaifo: GaifoConfig = GaifoConfig()
    id_feas: IdFeasConfig = IdFeasConfig()
    """Options of the id_feas and ral baselines (unused by the other methods)."""

    @field_validator("setting")
    @classmethod
    def _known_setting(cls, v: str) -> str:
        if v not in SETTINGS:
            raise ValueError(f"unknown setting {v!r} (known: {', '.join(sorted(SETTINGS))})")
        return v


def deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def set_dotted(d: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
        if not isinstance(d, dict):
            raise UsageError(f"config field {key}: {p} is not a section")
    d[parts[-1]] = value


def make_trial_config(raw: dict[str, Any], prefix: str = "") -> TrialConfig:
    """Validate ``raw`` over the setting's defaults; raise UsageError naming the bad field."""
    setting_name = raw.get("setting")
    if not isinstance(setting_name, str):
        raise UsageError(f"config field {prefix}setting: missing")
    try:
        setting = get_setting(setting_name)
    except KeyError as exc:
        raise UsageError(str(exc.args[0])) from None
    merged = deep_merge(dict(setting.defaults), raw)
    try:
        return TrialConfig.model_validate(merged)
    except ValidationError as exc:
        raise UsageError(describe_validation_error(exc, prefix)) from None


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """{'fmdp': {'gamma_f': 0.9}} -> {'fmdp.gamma_f': 0.9} (MLflow params, tables)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


class Resources(BaseModel):
    """CPU shares of one trial: its own process plus one actor per concurrently trained f-MDP.

    The local 2-core default runs two trials at once, each with 4 actors sharing half a core's
    reservation; on a cluster give each actor a whole CPU (e.g. trial_cpus 1, actor_cpus 1).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    trial_cpus: float = Field(0.5, gt=0)
    actor_cpus: float = Field(0.125, gt=0)
    max_actors: int = Field(4, ge=1)
    """Actors per trial; demonstrators beyond this wait for a free actor."""
    max_failures: int = Field(0, ge=0)
    """Retries of a failed trial."""


class SweepSpec(BaseModel):
    """A YAML sweep: a base trial, a grid over dotted fields, resources."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    experiment: str = Field(min_length=1)
    description: str = ""
    base: dict[str, Any]
    grid: dict[str, list[Any]] = {}
    resources: Resources = Resources()

    def trials(self) -> list[TrialConfig]:
        """Every grid point as a validated trial config, in grid order."""
        keys = list(self.grid)
        out = []
        for values in itertools.product(*(self.grid[k] for k in keys)):
            raw = copy.deepcopy(self.base)
            for k, v in zip(keys, values):
                set_dotted(raw, k, v)
            out.append(make_trial_config(raw, prefix=""))
        return out


def load_sweep_spec(path: str | Path) -> SweepSpec:
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"sweep spec {path} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise UsageError(f"sweep spec {path} does not parse as YAML{where}") from None
    return sweep_spec_from_dict(data, str(path))


def sweep_spec_from_dict(data: Any, source: str = "sweep spec") -> SweepSpec:
    if not isinstance(data, dict):
        raise UsageError(f"{source}: expected a mapping at the top level")
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise UsageError(f"{source}: " + describe_validation_error(exc)) from None
    for key, values in spec.grid.items():
        if not values:
            raise UsageError(f"{source}: grid field {key} has no values")
    spec.trials()  # validates every grid point now, before anything starts
    return spec
