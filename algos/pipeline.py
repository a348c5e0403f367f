"""The steps of a trial, each a function: demonstrations (build, load), one demonstrator's f-MDP
(``score_demonstrator``), D -> w per demonstrator, the baselines' weights, weighted GAIfO.

algos.trial composes them into a trial; the harness distributes ``score_demonstrator`` over Ray
actors.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm

from algos.baselines import id_feas_weights
from algos.config import DccConfig, FmdpConfig, GaifoConfig, GoalVaeConfig, IdFeasConfig, SailConfig, WeightConfig
from algos.demonstrations import DemonstrationError, DemonstrationSet, Trajectory
from algos.experts import ExpertPolicy, expert_demonstrations, scripted_demonstrations
from algos.feasibility import adaptive_sigma, distance_weights, split_pooled
from algos.fmdp import Scores, excursions, score_demonstrations, train_fmdp
from algos.gaifo import ExpertPairs, WeightedGaifo
from algos.imitation import ImitationResult, OnEval
from algos.seeds import demonstration_seed
from envs import Setting
from envs.physics import velocity_dims


def demonstration_path(root: Path, setting: str, demonstrator: str, draw: int = 0) -> Path:
    """``<root>/<setting>/<demonstrator>.npz``; another draw from the same experts (``draw`` K > 0)
    is ``<demonstrator>.draw<K>.npz``."""
    return Path(root) / setting / (f"{demonstrator}.npz" if draw == 0 else f"{demonstrator}.draw{draw}.npz")


def build_demonstrator(
    setting: Setting,
    name: str,
    root: Path,
    experts_root: Path | None = None,
    count: int | None = None,
    progress: Callable[[int], None] | None = None,
    draw: int = 0,
) -> Path:
    """Roll one demonstrator's expert out into ``count`` (default: the setting's) demonstrations.

    Point-mass demonstrators have scripted experts; MuJoCo ones load ``experts_root/<variant>``.
    Demonstrator k's episodes are seeded from ``seeds.demonstration_seed(k, draw)``: the files are
    reproducible, and draw K > 0 holds other episodes of the same experts (held out from whatever
    was chosen on draw 0).
    """
    if draw < 0:
        raise ValueError(f"draw must be >= 0, got {draw}")
    k = [d.name for d in setting.demonstrators].index(name)
    d = setting.demonstrators[k]
    count = d.count if count is None else count
    seed = demonstration_seed(k, draw)
    if "route" in d.expert:
        env = d.variant.make()
        ds = scripted_demonstrations(env, setting.name, d.name, d.expert["route"], count, seed=seed, progress=progress)
        env.close()
    else:
        if experts_root is None:
            raise ValueError(f"setting {setting.name!r} needs trained experts: give experts_root")
        expert = ExpertPolicy(Path(experts_root) / d.variant.name)
        ds = expert_demonstrations(d.variant.make, expert, setting.name, d.name, count, seed=seed, progress=progress)
    path = demonstration_path(root, setting.name, d.name, draw)
    ds.save(path)
    return path


CONTROL = "imitator"
"""Name of the positive control: the imitator's own expert's trajectories, feasible by construction."""


def imitator_demonstrations(
    setting: Setting, count: int, experts_root: Path | None = None, seed: int | None = None
) -> DemonstrationSet:
    """``count`` trajectories of the imitator's own expert in its own dynamics (the positive
    control of a feasibility score), made as the demonstrators' are: the point mass's planner
    along ``setting.imitator_expert``'s route with the same action noise, or the committed
    imitator expert (``experts_root/<imitator>``). Seeded after the demonstrators' episodes."""
    seed = demonstration_seed(len(setting.demonstrators)) if seed is None else seed
    if "route" in setting.imitator_expert:
        env = setting.imitator.make()
        ds = scripted_demonstrations(env, setting.name, CONTROL, setting.imitator_expert["route"], count, seed=seed)
        env.close()
        return ds
    if experts_root is None:
        raise ValueError(f"setting {setting.name!r} needs its imitator's trained expert: give experts_root")
    expert = ExpertPolicy(Path(experts_root) / setting.imitator.name)
    return expert_demonstrations(setting.imitator.make, expert, setting.name, CONTROL, count, seed=seed)


PACED = "imitator-x2"
"""Name of the negative control: the positive control's trajectories at twice their pace."""


def paced_demonstrations(control: DemonstrationSet, setting: Setting, factor: int = 2) -> DemonstrationSet:
    """``control``'s trajectories played ``factor`` times as fast, under the name ``PACED``: every
    ``factor``-th step, the velocities (MuJoCo's qvel, in the observation and in the state) times
    ``factor``, the rewards of the steps merged summed, the action of each merged step's first.

    The imitator's own motion, faster than its expert makes it: where the expert moves about as
    fast as the robot can (the locomotion settings' rewards ask for speed), it is beyond what the
    imitator can do, so a feasibility score worth trusting weighs it below the demonstrators (a
    negative control). It is not infeasible by construction where the expert moves slower than its
    robot allows. The paced trajectories are 1/``factor`` as long: where D's horizon reaches past
    their end (the point mass's 50-step episodes), D sums fewer steps and is smaller for that alone
    (``FmdpConfig.unequal_lengths``)."""
    if factor < 2:
        raise ValueError(f"the pace factor must be an integer >= 2, got {factor}")
    env = setting.imitator.make()
    vel = np.array(velocity_dims(env), dtype=np.int64)
    nq = int(vel[0]) if len(vel) else None  # qvel follows qpos, in the observation as in the state
    env.close()
    out = []
    for tr in control.trajectories:
        steps = len(tr) // factor
        if steps < 1:
            raise ValueError(f"a control trajectory of {len(tr)} steps is too short for pace {factor}")
        obs = tr.observations[: steps * factor + 1 : factor].copy()
        states = tr.states[: steps * factor + 1 : factor].copy()
        if nq is not None:
            obs[:, vel] *= factor
            states[:, nq:] *= factor
        rewards = tr.rewards[: steps * factor].reshape(steps, factor).sum(axis=1)
        out.append(Trajectory(obs, states, tr.actions[: steps * factor : factor].copy(), rewards))
    return DemonstrationSet(control.setting, PACED, control.gym_id, tuple(out), control.seed)


def build_demonstrations(
    setting: Setting,
    root: Path,
    experts_root: Path | None = None,
    counts: Mapping[str, int] | None = None,
    progress: Callable[[int], None] | None = None,
    draw: int = 0,
) -> dict[str, Path]:
    """Every demonstrator of ``setting``, one after another; ``counts`` overrides the setting's."""
    return {
        d.name: build_demonstrator(setting, d.name, root, experts_root, (counts or {}).get(d.name), progress, draw)
        for d in setting.demonstrators
    }


def builds_own_demonstrations(setting: Setting) -> bool:
    """Whether every demonstrator of ``setting`` is scripted (the point mass), so that its
    demonstrations are built on first use rather than by ``harness demos build``."""
    return all("route" in d.expert for d in setting.demonstrators)


def load_demonstrations(
    setting: Setting,
    root: Path,
    percentage: float = 100.0,
    seed: int = 0,
    build_missing: bool = True,
    draw: int = 0,
) -> dict[str, DemonstrationSet]:
    """Each demonstrator's demonstrations (draw ``draw``), subsampled to ``percentage``
    deterministically by seed.

    Scripted settings (the point mass) are built on first use; others need ``harness demos build``.
    """
    paths = {d.name: demonstration_path(root, setting.name, d.name, draw) for d in setting.demonstrators}
    missing = [n for n, p in paths.items() if not p.exists()]
    scripted = builds_own_demonstrations(setting)
    if missing and build_missing and scripted:
        build_demonstrations(setting, root, draw=draw)
    elif missing:
        flag = f" --draw {draw}" if draw else ""
        raise DemonstrationError(
            f"demonstration file {paths[missing[0]]} does not exist (run `harness demos build {setting.name}{flag}`)"
        )
    out = {}
    for d in setting.demonstrators:
        ds = DemonstrationSet.load(paths[d.name], expect_setting=setting.name, expect_demonstrator=d.name)
        want = tuple(setting.imitator.make().observation_space.shape or ())
        if (ds.obs_dim,) != want:
            raise DemonstrationError(
                f"demonstration file {paths[d.name]} has observations of width {ds.obs_dim}, "
                f"the imitator of {setting.name!r} has {want[0]}"
            )
        out[d.name] = ds.subset(percentage / 100.0, seed) if percentage < 100 else ds
    return out


def score_demonstrator(
    setting: Setting,
    demos: DemonstrationSet,
    config: FmdpConfig,
    seed: int,
) -> tuple[Scores, BaseAlgorithm]:
    """Train this demonstrator's f-MDP policy; return D(xi) for each of its demonstrations, and it."""
    make_imitator = setting.imitator.make
    policy = train_fmdp(make_imitator, demos, config, seed)
    return score_demonstrations(policy, make_imitator, demos, config, seed), policy


RELATIVE_FLOOR = 1e-9
"""Smallest excursion E divided by (a demonstration that never moves)."""


def relative_distances(scores: Mapping[str, np.ndarray], excursions: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """D / E per demonstration of every demonstrator (E floored at RELATIVE_FLOOR)."""
    return {n: np.asarray(scores[n]) / np.maximum(excursions[n], RELATIVE_FLOOR) for n in scores}


def demonstrator_weights(
    scores: Mapping[str, np.ndarray],
    config: WeightConfig,
    excursions: Mapping[str, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """w per trajectory for every demonstrator; C = -min D and sigma taken over all of them.

    With ``config.distance`` 'relative', D / E is weighed instead, E from ``excursions`` (same
    shapes as ``scores``: see ``excursions_for``).
    """
    names = list(scores)
    if config.distance == "relative":
        if excursions is None:
            raise ValueError("weights.distance 'relative' needs each demonstration's excursion E")
        scores = relative_distances(scores, excursions)
    all_d = np.concatenate([scores[n] for n in names])
    if config.sigma == "adaptive":
        sigma = adaptive_sigma(all_d)
    elif config.sigma == "adaptive-index":  # by name: the settings list their feasible demonstrators first
        sigma = adaptive_sigma(np.concatenate([scores[n] for n in sorted(names)]), order="index")
    else:
        sigma = float(config.sigma)
    return split_pooled(distance_weights(all_d, sigma), {n: len(scores[n]) for n in names})


def excursions_for(
    setting: Setting, demos: Mapping[str, DemonstrationSet], fmdp: FmdpConfig, config: WeightConfig
) -> dict[str, np.ndarray] | None:
    """E of every demonstration of ``demos`` (``algos.fmdp.excursions``) when ``config.distance``
    is 'relative', what ``demonstrator_weights`` then needs; None otherwise."""
    if config.distance != "relative":
        return None
    return {n: excursions(setting.imitator.make, demos[n], fmdp) for n in demos}


BASELINES = ("gail", "oracle", "infeasible", "id_feas", "ral")


def baseline_weights(
    method: str,
    setting: Setting,
    demos: Mapping[str, DemonstrationSet],
    id_feas: IdFeasConfig | None = None,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Weights of the methods without an f-MDP: gail (uniform), oracle (the setting's labels),
    infeasible (the labels' complement), id_feas (inverse-dynamics feasibility) and ral (id_feas
    times optimality)."""
    if method == "gail":
        return {n: np.ones(len(ds)) for n, ds in demos.items()}
    if method in ("oracle", "infeasible"):
        keep = method == "oracle"
        return {
            n: np.full(len(ds), 1.0 if setting.demonstrator(n).feasible == keep else 0.0) for n, ds in demos.items()
        }
    if method in ("id_feas", "ral"):
        w, _ = id_feas_weights(setting.imitator.make, demos, id_feas or IdFeasConfig(), seed, method == "ral")
        return w
    raise ValueError(f"method {method!r} needs feasibility scores (baselines: {', '.join(BASELINES)})")


def imitate(
    setting: Setting,
    demos: Mapping[str, DemonstrationSet],
    weights: Mapping[str, np.ndarray],
    config: GaifoConfig | GoalVaeConfig | SailConfig | DccConfig,
    seed: int,
    on_eval: OnEval | None = None,
    checkpoint_dir: Path | None = None,
) -> ImitationResult:
    """Stage 2 on the imitator from the weighted demonstrations: weighted GAIfO (a GaifoConfig),
    the goal VAE (a GoalVaeConfig), SAIL (a SailConfig) or DCC (a DccConfig); with
    ``checkpoint_dir``, checkpointed after every evaluation and resumed from a checkpoint found there."""
    names = list(demos)
    if isinstance(config, DccConfig):
        from algos.dcc import Dcc

        dcc = Dcc(
            setting.imitator.make, [demos[n] for n in names], [weights[n] for n in names], config, seed, checkpoint_dir
        )
        return dcc.learn(on_eval=on_eval)
    if isinstance(config, SailConfig):
        from algos.sail import Sail

        sail = Sail(
            setting.imitator.make, [demos[n] for n in names], [weights[n] for n in names], config, seed, checkpoint_dir
        )
        return sail.learn(on_eval=on_eval)
    if isinstance(config, GoalVaeConfig):
        from algos.goal_vae import WeightedGoalVae

        vae = WeightedGoalVae(
            setting.imitator.make, [demos[n] for n in names], [weights[n] for n in names], config, seed, checkpoint_dir
        )
        return vae.learn(on_eval=on_eval)
    horizon = setting.horizon if config.absorbing else None
    pairs = ExpertPairs.from_demonstrations([demos[n] for n in names], [weights[n] for n in names], horizon)
    return WeightedGaifo(setting.imitator.make, pairs, config, seed, checkpoint_dir).learn(on_eval=on_eval)
