"""One trial of the method without Ray or MLflow: its typed config, the method registry and the
recipe from demonstrations to weights to the imitator.

``trial_weights`` turns a trial's method and demonstrations into one weight per demonstration,
and ``run_trial`` adds weighted GAIfO. Stage 1 (one f-MDP per demonstrator) is whatever
``Stage1Scorer`` the caller passes: ``score_locally`` trains the f-MDPs one after another here;
harness.stage1 hands in Ray actors and the f-MDP cache. So ``algos`` alone reproduces a trial,
and the harness (``harness train``, ``harness feasibility``, a sweep's trials) holds no copy of it.

A method is one entry of ``METHODS``: adding one touches that registry (and its test) only.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, cast

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from algos.config import (
    MAX_TRIAL_SEED,
    AcquisitionConfig,
    DccConfig,
    FmdpConfig,
    GaifoConfig,
    GoalVaeConfig,
    IdFeasConfig,
    SailConfig,
    WeightConfig,
    name_in,
)
from algos.demonstrations import DemonstrationSet
from algos.seeds import fmdp_seed
from envs import SETTINGS, Setting, get_setting

if TYPE_CHECKING:  # the registry and the config stay light to import (the command line's help)
    from algos.fmdp import Scores
    from algos.imitation import ImitationResult, OnEval


@dataclass(frozen=True)
class Method:
    """One way to weigh the demonstrations."""

    name: str
    summary: str
    """One line for the command line's help."""
    stage1_options: str | None = None
    """Which of the setting's fragments (algos.presets: ``label_free``, ``tuned``) this method adds
    over the setting's budget; None adds none (the paper's stage-1 options)."""
    uses_fmdp: bool = False
    """Weights from the f-MDP feasibility (stage 1); otherwise from ``baseline``."""
    baseline: Callable[[Setting, Mapping[str, DemonstrationSet], TrialConfig], dict[str, np.ndarray]] | None = None
    estimates_feasibility: bool = True
    """Whether its weights estimate feasibility, so that an acquisition can spend its budget by
    them (gail's uniform weights and the oracle's labels do not)."""
    imitation: str | None = None
    """The stage 2 the method is (``sail``, ``dcc``); None: the trial's ``imitation``."""
    uses_id_feas: bool = False
    """Its weights come from the inverse-dynamics model of ``TrialConfig.id_feas``."""


def _baseline(name: str) -> Callable[[Setting, Mapping[str, DemonstrationSet], TrialConfig], dict[str, np.ndarray]]:
    def weights(setting: Setting, demos: Mapping[str, DemonstrationSet], cfg: TrialConfig) -> dict[str, np.ndarray]:
        from algos.pipeline import baseline_weights

        return baseline_weights(name, setting, demos, cfg.id_feas, cfg.seed)

    return weights


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("ours", "stage-1 options chosen without labels", "label_free", uses_fmdp=True),
        Method("ours-paper", "the paper's stage-1 options", None, uses_fmdp=True),
        Method(
            "ours-tuned",
            "the setting's label-chosen stage-1 options (an upper bound that used the labels)",
            "tuned",
            uses_fmdp=True,
        ),
        Method("gail", "uniform weights", baseline=_baseline("gail"), estimates_feasibility=False),
        Method("oracle", "the setting's feasibility labels", baseline=_baseline("oracle"), estimates_feasibility=False),
        Method(
            "infeasible",
            "only the demonstrators the setting labels infeasible (a diagnostic of how far they mislead: uses the labels)",
            baseline=_baseline("infeasible"),
            estimates_feasibility=False,
        ),
        Method("id_feas", "inverse-dynamics feasibility", baseline=_baseline("id_feas"), uses_id_feas=True),
        Method("ral", "id_feas times optimality", baseline=_baseline("ral"), uses_id_feas=True),
        Method(
            "sail",
            "SAIL (state alignment, Liu et al. 2020): uniform weights, its own stage 2",
            baseline=_baseline("gail"),
            estimates_feasibility=False,
            imitation="sail",
        ),
        Method(
            "dcc",
            "DCC (dynamics cycle-consistency, Zhang et al. 2021): uniform weights, its own stage 2",
            baseline=_baseline("gail"),
            estimates_feasibility=False,
            imitation="dcc",
        ),
    )
}
"""Every method a trial can run, by name."""


def sections_read(method: str, imitation: str, acquisition: bool) -> set[str]:
    """The top-level fields of ``TrialConfig`` that a trial of ``method`` with stage 2
    ``imitation`` reads (``TrialConfig.sections_in_use``); ``acquisition``: whether it has one."""
    m = METHODS[method]
    unused = {"gaifo", "goal_vae", "sail", "dcc"} - {imitation}
    if not m.uses_fmdp:
        unused |= {"fmdp", "weights"}
    if not m.uses_id_feas:
        unused.add("id_feas")
    if not acquisition:
        unused.add("acquisition")
    return set(TrialConfig.model_fields) - unused


class TrialConfig(BaseModel):
    """Everything that determines one trial."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    setting: Annotated[str, name_in("setting", SETTINGS, sort=True)]
    """A setting name (``harness settings`` lists them): the imitator and its demonstrators."""
    method: Annotated[str, name_in("method", METHODS)] = "ours"
    """The method that weighs the demonstrations (a name in algos.trial.METHODS; ``harness train
    --help`` lists each with what it does)."""
    seed: int = Field(0, ge=0, le=MAX_TRIAL_SEED, strict=True)
    """The trial's one seed (algos.seeds derives every other from it): an integer in 0..4294966
    (so that every derived seed stays below 2^32)."""
    demo_percentage: float = Field(100.0, gt=0, le=100)
    """Percentage of each demonstrator's demonstrations used (subset deterministic by seed)."""
    demo_draw: int = Field(0, ge=0, le=1000, strict=True)
    """Which draw of demonstrations from the same experts: 0 the default files, K > 0 other
    episodes (``harness demos build SETTING --draw K``; the point mass builds them itself), held
    out from anything chosen on draw 0."""
    fmdp: FmdpConfig = FmdpConfig()
    """Stage 1: the f-MDP of each demonstrator and the RL that solves it."""
    weights: WeightConfig = WeightConfig()
    """How stage 1's distances become the demonstrations' weights."""
    imitation: Literal["gaifo", "goal_vae", "sail", "dcc"] = "gaifo"
    """Stage 2: weighted GAIfO (``gaifo``, every setting); the goal VAE of the paper's robot
    experiment (``goal_vae``: the settings whose imitator has a controlled point, the point mass
    and the robot arm); SAIL's state alignment (``sail``: the ``sail`` method, or any method's
    weights in SAIL); DCC's translated demonstrations (``dcc``: the ``dcc`` method, or any method's
    weights in DCC). A method with its own stage 2 (``sail``, ``dcc``) sets it."""
    gaifo: GaifoConfig = GaifoConfig()
    """Stage 2's weighted GAIfO (used with ``imitation: gaifo``)."""
    goal_vae: GoalVaeConfig = GoalVaeConfig()
    """Options of the goal VAE (used with ``imitation: goal_vae``)."""
    sail: SailConfig = SailConfig()
    """Options of SAIL (used with ``imitation: sail``)."""
    dcc: DccConfig = DccConfig()
    """Options of DCC (used with ``imitation: dcc``)."""
    id_feas: IdFeasConfig = IdFeasConfig()
    """Options of the id_feas and ral baselines (unused by the other methods)."""
    acquisition: AcquisitionConfig | None = None
    """Start from a few demonstrations per demonstrator and acquire more under a budget (D.2)."""

    def sections_in_use(self) -> set[str]:
        """The top-level fields this trial reads: stage 1's (``fmdp``, ``weights``) only for a
        method with an f-MDP, ``id_feas`` only for the methods built on it, the options of its own
        stage 2 only, ``acquisition`` only where set. The others hold values nothing reads."""
        return sections_read(self.method, self.imitation, self.acquisition is not None)

    @property
    def stage2_steps(self) -> int:
        """Stage 2's budget in the steps of its learning curve: GAIfO's and SAIL's environment
        steps, the goal VAE's training iterations, DCC's gradient steps of its action maps."""
        return {
            "goal_vae": self.goal_vae.iterations,
            "sail": self.sail.steps,
            "dcc": self.dcc.epochs * self.dcc.steps_per_epoch,
        }.get(self.imitation, self.gaifo.steps)

    @property
    def stage2(self) -> GaifoConfig | GoalVaeConfig | SailConfig | DccConfig:
        """The options of the trial's stage 2."""
        return cast(GaifoConfig | GoalVaeConfig | SailConfig | DccConfig, getattr(self, self.imitation))

    @model_validator(mode="before")
    @classmethod
    def _method_sets_its_stage2(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("method") in METHODS:
            own = METHODS[data["method"]].imitation
            if own is not None:
                given = data.get("imitation", own)
                if given != own:
                    raise ValueError(f"method {data['method']} is its own stage 2 (imitation {own}), not {given}")
                return {**data, "imitation": own}
        return data

    @model_validator(mode="after")
    def _goal_vae_needs_a_controlled_point(self) -> TrialConfig:
        if self.imitation == "goal_vae" and "route" not in get_setting(self.setting).imitator_expert:
            scripted = ", ".join(n for n, s in SETTINGS.items() if "route" in s.imitator_expert)
            raise ValueError(
                f"imitation goal_vae steers a controlled point, which setting {self.setting!r} has not "
                f"(settings with one: {scripted})"
            )
        return self

    @model_validator(mode="after")
    def _acquisition_uses_every_demonstration(self) -> TrialConfig:
        if self.acquisition is not None and self.demo_percentage != 100:
            raise ValueError("acquisition chooses its own demonstrations: leave demo_percentage at 100")
        return self


ADDED_LATER: dict[tuple[str, ...], Any] = {
    ("fmdp", "episode_end"): "truncated",
    ("fmdp", "time_along"): "demonstration",
}
"""Trial-config fields added after sweeps had run, each at the value that does what the harness
did before it existed. ``canonical_trial`` leaves them out there, so a trial of such a sweep and
the same trial today have one key (``harness.trial.trial_key``): the sweep resumes (``--resume``)
and others extend it (``extends``). A field added later joins this list, at that value."""


DEFAULT_CHANGED: dict[tuple[str, str], tuple[Any, Any]] = {
    ("id_feas", "network"): ("residual", "authors"),
}
"""Trial-config fields whose default changed after sweeps had run: (earlier default, default).
In a trial that does not read the field's section (``sections_read``: an ``ours`` or ``gail``
trial does not read ``id_feas``) and holds the default, ``canonical_trial`` puts the earlier one,
so that the new default does not change the key of a trial it cannot change (any other value
stays: it was keyed so before). A trial that reads the field keeps its value: under the new
default it is another trial (pin the earlier value in a spec to resume one)."""


def canonical_trial(trial: Mapping[str, Any]) -> dict[str, Any]:
    """A dumped trial config (``TrialConfig.model_dump(mode="json")``, or one a sweep saved before
    some fields existed) without the fields of ``ADDED_LATER`` at their earlier behaviour, and
    with the fields of ``DEFAULT_CHANGED`` at their earlier default where the trial does not read
    them: what identifies the trial across versions of the harness."""
    out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in trial.items()}
    method = METHODS.get(str(out.get("method")))
    if method is not None:
        read = sections_read(method.name, str(out.get("imitation", "gaifo")), bool(out.get("acquisition")))
        for (section, name), (earlier, default) in DEFAULT_CHANGED.items():
            fields = out.get(section)
            if section not in read and isinstance(fields, dict) and fields.get(name) == default:
                fields[name] = earlier
    for (section, name), value in ADDED_LATER.items():
        fields = out.get(section)
        if isinstance(fields, dict) and name in fields and fields[name] == value:
            del fields[name]
    return out


@dataclass(frozen=True)
class Stage1Result:
    """Stage 1's outcome for one demonstrator."""

    scores: Scores
    key: str = ""
    """Its f-MDP cache key (empty without a cache)."""
    trained: bool = True
    """False when the cache had it."""


Stage1Scorer = Callable[[str, Mapping[str, DemonstrationSet], FmdpConfig, int], Mapping[str, Stage1Result]]
"""(setting, demonstrations per demonstrator, f-MDP options, trial seed) -> each demonstrator's
stage-1 result, demonstrator k's f-MDP seeded ``seeds.fmdp_seed(seed, k)``."""


def score_locally(
    setting: str, demos: Mapping[str, DemonstrationSet], config: FmdpConfig, seed: int
) -> dict[str, Stage1Result]:
    """Stage 1 here, one demonstrator after another, no cache."""
    from algos.pipeline import score_demonstrator

    s = get_setting(setting)
    return {
        name: Stage1Result(score_demonstrator(s, ds, config, fmdp_seed(seed, k))[0])
        for k, (name, ds) in enumerate(demos.items())
    }


def stage1(
    setting: str,
    demos: Mapping[str, DemonstrationSet],
    fraction: float,
    seed: int,
    config: FmdpConfig,
    score_all: Stage1Scorer = score_locally,
) -> tuple[dict[str, np.ndarray], Mapping[str, Stage1Result]]:
    """D of each demonstrator's seed-``seed`` subset of ``fraction`` of ``demos`` (the full sets).

    ``config.train_on`` 'subset' trains the f-MDPs on the subsets; 'all' trains them on the full
    sets (their cache keys do not depend on the fraction) and picks the subset's scores.
    Returns (D per demonstrator over its subset, stage-1 results).
    """
    idx = {n: ds.subset_indices(fraction, seed) for n, ds in demos.items()}
    train_sets = dict(demos) if config.train_on == "all" else {n: ds.select(idx[n]) for n, ds in demos.items()}
    results = score_all(setting, train_sets, config, seed)
    if config.train_on == "all":
        return {n: r.scores.distances[idx[n]] for n, r in results.items()}, results
    return {n: r.scores.distances for n, r in results.items()}, results


@dataclass(frozen=True)
class TrialWeights:
    """What weighs a trial's demonstrations."""

    demos: dict[str, DemonstrationSet]
    """The trial's demonstrations: each demonstrator's seed-``seed`` subset of ``demo_percentage``."""
    weights: dict[str, np.ndarray]
    """One weight per demonstration of ``demos``."""
    distances: dict[str, np.ndarray] | None = None
    """D per demonstration (methods with an f-MDP)."""
    stage1: Mapping[str, Stage1Result] | None = None


def trial_weights(
    cfg: TrialConfig,
    full: Mapping[str, DemonstrationSet],
    score_all: Stage1Scorer = score_locally,
) -> TrialWeights:
    """The weights of ``cfg``'s method on ``full`` (every demonstrator's full set, or what the
    acquisition acquired), over the trial's subset."""
    from algos.pipeline import demonstrator_weights, excursions_for

    setting = get_setting(cfg.setting)
    fraction = cfg.demo_percentage / 100.0
    demos = {n: ds.subset(fraction, cfg.seed) for n, ds in full.items()}
    method = METHODS[cfg.method]
    if method.uses_fmdp:
        distances, results = stage1(cfg.setting, full, fraction, cfg.seed, cfg.fmdp, score_all)
        excursions = excursions_for(setting, demos, cfg.fmdp, cfg.weights)
        weights = demonstrator_weights(distances, cfg.weights, excursions)
        return TrialWeights(demos, weights, distances, results)
    assert method.baseline is not None, f"method {method.name} has neither an f-MDP nor a baseline"
    return TrialWeights(demos, method.baseline(setting, demos, cfg))


def run_trial(
    cfg: TrialConfig,
    full: Mapping[str, DemonstrationSet],
    score_all: Stage1Scorer = score_locally,
    on_eval: OnEval | None = None,
    checkpoint_dir: Path | None = None,
    on_weights: Callable[[TrialWeights], Any] | None = None,
) -> tuple[TrialWeights, ImitationResult]:
    """Weights, then stage 2 (``cfg.imitation``) on the imitator. ``on_weights`` sees the weights
    before stage 2 starts; ``on_eval`` and ``checkpoint_dir`` as in algos.pipeline.imitate."""
    from algos.pipeline import imitate

    tw = trial_weights(cfg, full, score_all)
    if on_weights is not None:
        on_weights(tw)
    result = imitate(
        get_setting(cfg.setting),
        tw.demos,
        tw.weights,
        cfg.stage2,
        cfg.seed,
        on_eval=on_eval,
        checkpoint_dir=checkpoint_dir,
    )
    return tw, result
