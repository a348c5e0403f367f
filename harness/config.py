"""The trial and sweep schema, validated once at the edge (CLI or sweep spec).

A trial (algos.trial.TrialConfig) is a setting, a method, a seed, a demonstration percentage and
the options of each stage (algos.config). Its defaults are the paper's, overlaid by the setting's
budget and its method's stage-1 options (algos.presets), overlaid by what the user gives.
"""

from __future__ import annotations

import copy
import itertools
import json
import re
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from algos.config import MAX_SEED, deep_merge
from algos.presets import options_of
from algos.trial import METHODS, TrialConfig
from envs import get_setting
from harness.errors import UsageError, describe_validation_error


def set_dotted(d: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
        if not isinstance(d, dict):
            raise UsageError(f"config field {key}: {p} is not a section")
    d[parts[-1]] = value


def make_trial_config(raw: dict[str, Any], prefix: str = "") -> TrialConfig:
    """Validate ``raw`` over the setting's defaults and the stage-1 options of its method
    (``algos.trial.METHODS``); raise UsageError naming the bad field."""
    setting_name = raw.get("setting")
    if not isinstance(setting_name, str):
        raise UsageError(f"config field {prefix}setting: missing")
    try:
        get_setting(setting_name)
    except KeyError as exc:
        raise UsageError(str(exc.args[0])) from None
    presets = options_of(setting_name)
    base = presets.budget.options()
    method = METHODS.get(str(raw.get("method", "ours")))
    if method is not None and method.stage1_options is not None:
        base = deep_merge(base, getattr(presets, method.stage1_options).options())
    merged = deep_merge(base, raw)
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


def param_strings(config: dict[str, Any]) -> dict[str, str]:
    """A (possibly partial) trial config as MLflow params: flattened, every value a string."""
    return {k: str(v) for k, v in flatten(config).items()}


class Resources(BaseModel):
    """CPU shares of one trial: its own process plus one actor per concurrently trained f-MDP.

    The local 2-core default runs two trials at once, each training its f-MDPs one after another
    in one actor (on 2 cores more actors only start more processes and time-share the cores:
    BENCHMARKS.md, "Trial resources on 2 cores"); on a cluster give the trial and each actor a
    whole CPU and an actor per demonstrator (e.g. trial_cpus 1, actor_cpus 1, max_actors 4).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    trial_cpus: float = Field(0.5, gt=0)
    """CPUs Ray reserves for the trial's own process (stage 2 runs there)."""
    actor_cpus: float = Field(0.5, gt=0)
    """CPUs Ray reserves for each f-MDP actor of the trial."""
    max_actors: int = Field(1, ge=1)
    """Actors per trial; demonstrators beyond this wait for a free actor."""
    max_failures: int = Field(0, ge=0)
    """Retries of a failed trial."""
    reuse_processes: bool = True
    """A finished trial's process runs the next pending trial of the same resources (Tune's
    ``reuse_actors``), and its f-MDP actors stay up, idle while stage 2 runs, for that trial's
    stage 1: each later trial is spared the imports of new processes (about 5 s of CPU each).
    Every trial seeds its own generators, so its outcome does not depend on it."""


class Distribution(BaseModel):
    """One continuous (or integer, or categorical) knob of an Optuna search."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["uniform", "loguniform", "randint", "choice"]
    """How the knob is sampled: uniform or log-uniform between low and high, an integer in [low, high), or one of values."""
    low: float | None = None
    """Lower bound (uniform, loguniform, randint)."""
    high: float | None = None
    """Upper bound (uniform, loguniform, randint)."""
    values: list[Any] | None = None
    """The candidates of a choice."""

    @model_validator(mode="after")
    def _bounds(self) -> Distribution:
        if self.type == "choice":
            if not self.values:
                raise ValueError("a choice needs a non-empty `values` list")
        elif self.low is None or self.high is None or not self.low < self.high:
            raise ValueError(f"{self.type} needs low < high")
        elif self.type == "loguniform" and self.low <= 0:
            raise ValueError("loguniform needs low > 0")
        return self

    def to_tune(self) -> Any:
        from ray import tune

        low, high, values = float(self.low or 0.0), float(self.high or 0.0), list(self.values or [])
        if self.type == "uniform":
            return tune.uniform(low, high)
        if self.type == "loguniform":
            return tune.loguniform(low, high)
        if self.type == "randint":
            return tune.randint(int(low), int(high))  # high excluded
        return tune.choice(values)

    def corners(self) -> list[Any]:
        """Values that bound what the search may sample (to validate the trial config up front)."""
        if self.type == "choice":
            return list(self.values or [])
        low, high = float(self.low or 0.0), float(self.high or 0.0)  # set: the validator checked
        if self.type == "randint":
            return [int(low), int(high) - 1]
        return [self.low, self.high]


class Search(BaseModel):
    """An Optuna search (TPE) over continuous knobs, instead of a grid (the two do not mix).

    Optimises the final expected return (``eval/return`` of the trial's last result, maximised);
    ``num_samples`` trials, at most ``max_concurrent`` at once (TPE learns from finished ones).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    algorithm: Literal["optuna"] = "optuna"
    """The search algorithm: Optuna's TPE (the only one)."""
    space: dict[str, Distribution] = Field(min_length=1)
    """Dotted field to the distribution it is sampled from."""
    num_samples: int = Field(8, ge=1)
    """Trials the search runs in all."""
    max_concurrent: int = Field(2, ge=1)
    """Trials sampled and run at the same time."""
    seed: int = Field(0, ge=0, le=MAX_SEED)
    """Seed of Optuna's sampler (the trials' own seed is the base's ``seed`` field)."""


class Scheduler(BaseModel):
    """Early stopping of imitation trials: ASHA on ``eval/return`` against environment steps.

    Rungs at ``grace_steps * reduction_factor**k`` GAIfO steps; at each rung a trial below the top
    1/reduction_factor of those that reached it stops. Stopped trials are counted in the analysis
    (``summary/trials_stopped_early``) and left out of its statistics.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["asha"] = "asha"
    """The scheduler: ASHA (the only one)."""
    grace_steps: int = Field(gt=0)
    """GAIfO environment steps before a trial can first be stopped (the first rung)."""
    reduction_factor: float = Field(3.0, gt=1)
    """Rungs lie this factor apart; at each, the top 1/reduction_factor go on."""


class Profile(BaseModel):
    """A named variant of a spec (e.g. ``local``: budgets for 2 cores): ``base`` is merged over
    the spec's base; ``grid``, ``search``, ``scheduler``, ``resources`` and ``extends`` replace the
    spec's."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    description: str = ""
    """One line on what the profile changes."""
    base: dict[str, Any] = {}
    """Merged over the spec's base, section by section."""
    grid: dict[str, list[Any]] | None = None
    """Replaces the spec's grid, where given."""
    search: Search | None = None
    """Replaces the spec's search, where given."""
    scheduler: Scheduler | None = None
    """Replaces the spec's scheduler, where given."""
    resources: Resources | None = None
    """Replaces the spec's resources, where given."""
    extends: list[str] | None = None
    """Replaces the spec's ``extends``, where given."""


class SweepSpec(BaseModel):
    """A YAML sweep: a base trial, a grid over dotted fields (or an Optuna search), resources,
    an optional early-stopping scheduler and named profiles."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    experiment: str = Field(pattern=r"^[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}$")
    """A plain name (letters, digits, '.', '_', '-'; not starting with '.'): it names folders
    under the harness home and the MLflow experiment."""
    description: str = ""
    """One line on what the sweep asks; shown in the MLflow parent run and the results file."""
    base: dict[str, Any]
    """The trial every grid point starts from (a TrialConfig as a mapping; dotted grid keys override its fields)."""
    grid: dict[str, list[Any]] = {}
    """Field (dotted, e.g. ``weights.sigma``) to the values it takes; the trials are the product of all lists."""
    search: Search | None = None
    """An Optuna search over continuous knobs instead of a grid."""
    scheduler: Scheduler | None = None
    """Early stopping of the imitation trials (ASHA); none: every trial runs its whole budget."""
    resources: Resources = Resources()
    """CPU shares of each trial and of its f-MDP actors."""
    profiles: dict[str, Profile] = {}
    """Named variants of the spec (``harness sweep SPEC --profile NAME``)."""
    extends: list[str] = []
    """Experiments whose finished trials this grid's trials go on from, so that a budget can be
    raised without training again the steps already trained: each trial starts from the final
    checkpoint (generator, discriminator, optimisers, normalisation, replay buffer, random
    states and evaluations) of the one finished trial of those sweeps whose config differs from
    its own only in a smaller ``gaifo.steps``. Only GAIfO trials whose step size does not decay
    (``gaifo.step_decay`` 0: a decaying schedule depends on the budget) can be extended; a trial
    with no such source is refused before anything is written."""

    @model_validator(mode="after")
    def _grid_or_search(self) -> SweepSpec:
        if self.search is not None and self.grid:
            raise ValueError("a spec has a grid or an Optuna search, not both")
        if self.search is not None and self.extends:
            raise ValueError("extends continues a grid's trials; an Optuna search samples its own")
        for name in self.extends:
            if not re.fullmatch(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}", name):
                raise ValueError(f"extends names an experiment, not {name!r}")
            if name == self.experiment:
                raise ValueError(f"extends names the sweep's own experiment {name!r} (--resume goes on with it)")
        for key, values in self.grid.items():
            seen = [json.dumps(v, sort_keys=True) for v in values]
            twice = next((v for v in values if seen.count(json.dumps(v, sort_keys=True)) > 1), None)
            if twice is not None:  # two trials of one grid point would share one done marker and checkpoint
                raise ValueError(f"grid {key} lists {twice!r} more than once")
            if not values:
                raise ValueError(f"grid {key} lists no value")
        return self

    def with_profile(self, name: str) -> SweepSpec:
        """This spec under profile ``name``; its experiment is named ``<experiment>-<name>`` so
        its runs stay apart from the full-scale ones."""
        if name not in self.profiles:
            known = ", ".join(sorted(self.profiles)) or "none"
            raise UsageError(f"sweep spec {self.experiment!r} has no profile {name!r} (profiles: {known})")
        prof = self.profiles[name]
        data = self.model_dump(mode="json", exclude={"profiles"})
        data["experiment"] = f"{self.experiment}-{name}"
        data["description"] = prof.description or self.description
        data["base"] = deep_merge(self.base, prof.base)
        if prof.grid is not None:
            data["grid"], data["search"] = prof.grid, None
        if prof.search is not None:
            data["search"], data["grid"] = prof.search.model_dump(mode="json"), {}
        for key in ("scheduler", "resources"):
            if getattr(prof, key) is not None:
                data[key] = getattr(prof, key).model_dump(mode="json")
        if prof.extends is not None:
            data["extends"] = prof.extends
        try:
            return SweepSpec.model_validate(data)
        except ValidationError as exc:
            raise UsageError(describe_validation_error(exc)) from None

    def n_trials(self) -> int:
        return self.search.num_samples if self.search else len(self.trials())

    def trials(self) -> list[TrialConfig]:
        """Every grid point as a validated trial config, in grid order. For a search: the base
        with each knob at each of its bounds (what validation needs; the trials are sampled)."""
        if self.search is not None:
            out = []
            for key, dist in self.search.space.items():
                for value in dist.corners():
                    raw = copy.deepcopy(self.base)
                    set_dotted(raw, key, value)
                    out.append(make_trial_config(raw, prefix=""))
            return out
        keys = list(self.grid)
        out = []
        for values in itertools.product(*(self.grid[k] for k in keys)):
            raw = copy.deepcopy(self.base)
            for k, v in zip(keys, values):
                set_dotted(raw, k, v)
            out.append(make_trial_config(raw, prefix=""))
        _refuse_one_trial_twice(out)
        return out


def _refuse_one_trial_twice(trials: list[TrialConfig]) -> None:
    """A UsageError where two grid points differ only in fields their trial does not read
    (``TrialConfig.sections_in_use``: another stage 2's options, stage 1's in a method without
    one): they would train the same trial twice and count its seed twice in every table."""
    seen: dict[str, int] = {}
    for i, t in enumerate(trials):
        dump = t.model_dump(mode="json")
        used = json.dumps({k: v for k, v in dump.items() if k in t.sections_in_use()}, sort_keys=True)
        if used in seen:
            other = flatten(trials[seen[used]].model_dump(mode="json"))
            differ = sorted(k for k, v in flatten(dump).items() if other.get(k) != v)
            raise UsageError(
                f"grid points {seen[used] + 1} and {i + 1} are one trial ({t.setting} {t.method} seed {t.seed}): "
                f"they differ only in {', '.join(differ)}, which a {t.method} trial does not read; "
                "grid that key only for the methods that read it (a profile of their own)"
            )
        seen[used] = i


def resolve_trial(config: dict[str, Any]) -> dict[str, Any]:
    """The trial config (JSON dict) of one Tune trial: the grid point, or for a search the base
    with the sampled values (``config["search"]``) set, validated like any trial."""
    if not config.get("search"):
        return config["trial"]
    raw = copy.deepcopy(config["trial"])
    for key, value in config["search"].items():
        set_dotted(raw, key, value)
    return make_trial_config(raw).model_dump(mode="json")


def load_sweep_spec(path: str | Path) -> SweepSpec:
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"sweep spec {path} is a folder, not a YAML file")
    if not path.is_file():
        raise UsageError(f"sweep spec {path} does not exist")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise UsageError(f"sweep spec {path} is not UTF-8 text (byte {exc.start})") from None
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
    for name, prof in spec.profiles.items():
        for key, values in (prof.grid or {}).items():
            if not values:
                raise UsageError(f"{source}: profile {name}: grid field {key} has no values")
    spec.trials()  # validates every grid point now, before anything starts
    for name in spec.profiles:
        try:
            spec.with_profile(name).trials()
        except UsageError as exc:
            raise UsageError(f"{source}: profile {name}: {exc}") from None
    return spec
