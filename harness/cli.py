"""The ``harness`` command line: demo, settings, demos build, feasibility, train, sweep, ui."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shlex
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn, get_args

from algos.config import BACKBONES, MAX_COUNT, MAX_SEED, FmdpConfig, WeightConfig
from algos.demonstrations import DemonstrationError
from algos.trial import METHODS, TrialConfig
from harness import console
from harness.errors import SweepStopped, UsageError

DEMO_SPEC: dict[str, Any] = {
    "experiment": "demo",
    "description": "ours vs gail on the point-mass world, 3 held-out seeds, local 2-CPU Ray",
    "base": {"setting": "pointmass"},
    "grid": {"method": ["ours", "gail"], "seed": [100, 101, 102]},
}
"""The embedded spec of ``harness demo`` (sweeps/demo.yaml is the same, for ``harness sweep``)."""


class _Formatter(argparse.HelpFormatter):
    """Help with each option's default, where it has one."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if (
            action.default not in (None, False, argparse.SUPPRESS)
            and "%(default)" not in text
            and action.option_strings
        ):
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _choices(model: type[Any], name: str) -> tuple[str, ...]:
    """The string values a config field's Literal allows (the schema is the one home of the set)."""
    args = [a for a in get_args(model.model_fields[name].annotation)]
    flat = [x for a in args for x in (get_args(a) or (a,))]  # Literal[...] | None and the like
    return tuple(str(x) for x in flat if isinstance(x, str))


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("feasibility-harness")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown"


def _sigma(text: str) -> float | str:
    if text in ("adaptive", "adaptive-index"):
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, 'adaptive' or 'adaptive-index', got {text!r}") from None


def _horizon(text: str) -> int | str:
    if text in ("auto", "full"):
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of steps, 'auto' or 'full', got {text!r}") from None


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 1..65535, got {port}")
    return port


def _run_id(text: str) -> str:
    if not text.isalnum():  # MLflow run ids are hex; anything else would be pasted into a search filter
        raise argparse.ArgumentTypeError(f"an MLflow run id is letters and digits, got {text!r}")
    return text


def _add_verbosity(parser: argparse.ArgumentParser) -> None:
    """-q / -v on every command (each leaf of the subcommand tree)."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if subs:
        for child in subs[0].choices.values():
            _add_verbosity(child)
        return
    g = parser.add_mutually_exclusive_group()
    g.add_argument("-q", "--quiet", action="store_true", help="print results only: no progress lines or bars")
    g.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="also show Ray's, Tune's and MLflow's own output and warnings here (otherwise in a log file under logs/)",
    )


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="harness", description="Feasibility-weighted imitation from demonstrators with other dynamics.")
    p.add_argument("--version", action="version", version=f"harness {_version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    dm = sub.add_parser("demo", help="small end-to-end sweep on the point-mass world (ours vs gail, 3 held-out seeds)")
    dm.add_argument("--json", action="store_true", help="print one JSON object on stdout (progress lines go to stderr)")

    s = sub.add_parser("settings", help="list every setting with its imitator and demonstrators")
    s.add_argument("--json", action="store_true", help="print JSON")

    d = sub.add_parser("demos", help="demonstrations")
    dsub = d.add_subparsers(dest="demos_command", required=True, parser_class=_Parser)
    b = dsub.add_parser("build", help="build settings' demonstrations from their experts")
    b.add_argument("settings", nargs="+", metavar="SETTING", help="setting names, or 'all'")
    b.add_argument("--count", type=int, help="at most this many demonstrations per demonstrator (a quick subset)")
    b.add_argument(
        "--draw",
        type=int,
        default=0,
        help="another draw of episodes from the same experts (K > 0: <demonstrator>.drawK.npz; trials pick it with demo_draw)",
    )
    b.add_argument("--json", action="store_true", help="print JSON (one object per demonstrator built)")
    dl = dsub.add_parser(
        "list",
        help="the built demonstrations: count, return, share of the imitator's ceiling, content hash",
    )
    dl.add_argument("settings", nargs="*", metavar="SETTING", help="setting names, or 'all' (default: all)")
    dl.add_argument("--draw", type=int, default=0, help="the draw to list (0: the first)")
    dl.add_argument("--json", action="store_true", help="print JSON (one object per demonstrator)")
    im = dsub.add_parser("import", help="import a Minari dataset as one demonstrator's demonstrations")
    im.add_argument("setting", help="the setting whose demonstrator this is (harness settings lists them)")
    im.add_argument("demonstrator", help="the demonstrator's name in that setting")
    im.add_argument("path", help="the Minari dataset folder (with data/metadata.json)")
    im.add_argument(
        "--obs-is-state",
        action="store_true",
        help="the observation is the full physics state (no qpos/qvel in the infos)",
    )
    im.add_argument("--json", action="store_true", help="print one JSON object (what was imported, where)")

    e = sub.add_parser("experts", help="expert policies of the MuJoCo dynamics variants")
    esub = e.add_subparsers(dest="experts_command", required=True, parser_class=_Parser)
    et = esub.add_parser("train", help="train (or continue) experts on Ray, one task per variant")
    et.add_argument("settings", nargs="*", help="settings whose variants to train (default: all)")
    et.add_argument("--steps", type=int, default=1_000_000, help="environment steps per expert in this call")
    et.add_argument(
        "--algorithm",
        choices=("ppo", "sac"),
        default="ppo",
        help="the experts' algorithm and its recipe (sac trains from scratch only: add --fresh)",
    )
    et.add_argument("--seed", type=int, default=0, help="the training seed (one candidate; --seeds for several)")
    et.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        help="one candidate per seed, in parallel; the best expected return is kept if it beats the committed expert",
    )
    et.add_argument("--fresh", action="store_true", help="start over instead of continuing")
    et.add_argument("--variant", action="append", help="only this variant (repeatable), e.g. Hopper-gravity15")
    et.add_argument("--address", help="Ray cluster address (default: local 2-CPU Ray)")
    et.add_argument(
        "--json", action="store_true", help="print JSON (one object per expert; progress lines go to stderr)"
    )
    el = esub.add_parser("list", help="markdown table of every expert's budget and return")
    el.add_argument("settings", nargs="*")
    el.add_argument("--json", action="store_true", help="print JSON (one object per expert)")

    f = sub.add_parser("feasibility", help="stage 1 alone: f-MDP per demonstrator, weights")
    f.add_argument("setting")
    f.add_argument("--steps", type=int, help="f-MDP training steps per demonstrator")
    f.add_argument("--gamma-f", type=float, help="f-MDP discount gamma_f in [0.01, 1]")
    f.add_argument("--sigma", type=_sigma, help="weight temperature (> 0), 'adaptive' or 'adaptive-index'")
    f.add_argument(
        "--distance",
        choices=_choices(WeightConfig, "distance"),
        help="weigh D ('raw', the paper's) or D / excursion ('relative')",
    )
    f.add_argument("--metric", choices=_choices(FmdpConfig, "metric"), help="f_dis's distance")
    f.add_argument("--conditioning", choices=_choices(FmdpConfig, "conditioning"), help="what the f-MDP policy sees")
    f.add_argument(
        "--time-along",
        choices=_choices(FmdpConfig, "time_along"),
        help="with --conditioning time, t/T along the whole demonstration or along the f-MDP's episode",
    )
    f.add_argument(
        "--episode-end",
        choices=_choices(FmdpConfig, "episode_end"),
        help="an f-MDP episode's end: a time limit the RL bootstraps over, or a termination (the paper's code)",
    )
    f.add_argument("--rl", choices=_choices(FmdpConfig, "rl"), help="the f-MDP's RL algorithm (trpo: the paper's)")
    f.add_argument("--horizon", type=_horizon, help="f-MDP horizon: steps, 'auto' or 'full'")
    f.add_argument("--rollouts", type=int, help="K scoring rollouts per demonstration (stochastic dynamics)")
    f.add_argument("--windows", type=int, help="start points per demonstration (1: s^d_0 only, the paper's)")
    f.add_argument("--percentage", type=float, help="demonstration percentage (subset by seed)")
    f.add_argument("--draw", type=int, help="which draw of demonstrations (harness demos build --draw K)")
    f.add_argument("--no-cache", action="store_true", help="train every f-MDP even if the cache has it")
    f.add_argument(
        "--method",
        default="ours",
        choices=[m.name for m in METHODS.values() if m.uses_fmdp],
        help="whose stage-1 options: " + "; ".join(f"{m.name} ({m.summary})" for m in METHODS.values() if m.uses_fmdp),
    )
    f.add_argument("--seed", type=int, default=0, help="the f-MDPs' training seed (and the subset's, below 100%%)")
    f.add_argument("--json", action="store_true", help="print one JSON object on stdout")

    t = sub.add_parser("train", help="one trial: weights then stage 2 (weighted GAIfO or the goal VAE)")
    t.add_argument("setting")
    t.add_argument(
        "--method",
        default="ours",
        choices=list(METHODS),
        help="; ".join(f"{m.name} ({m.summary})" for m in METHODS.values()),
    )
    t.add_argument("--backbone", choices=list(BACKBONES), help="GAIfO's preset (paper: TRPO, the paper's code)")
    t.add_argument(
        "--imitation",
        choices=_choices(TrialConfig, "imitation"),
        help="stage 2: weighted GAIfO (the default); the goal VAE of the paper's robot experiment (point mass, "
        "panda); SAIL (the sail method's own); DCC (the dcc method's own)",
    )
    t.add_argument(
        "--steps",
        type=int,
        help="stage 2's budget: GAIfO's and SAIL's environment steps, the goal VAE's iterations, DCC's epochs",
    )
    t.add_argument("--fmdp-steps", type=int, help="f-MDP training steps per demonstrator")
    t.add_argument("--draw", type=int, default=0, help="which draw of demonstrations (harness demos build --draw K)")
    t.add_argument("--seed", type=int, default=0, help="the trial's seed (both stages)")
    t.add_argument("--json", action="store_true", help="print one JSON object on stdout")

    w = sub.add_parser("sweep", help="run a YAML sweep spec with Ray Tune")
    w.add_argument("spec")
    w.add_argument("--address", help="Ray cluster address (default: local 2-CPU Ray, or the job's cluster)")
    w.add_argument("--profile", help="run the spec's named profile, e.g. local (2 cores)")
    w.add_argument(
        "--resume",
        action="store_true",
        help="continue this spec's interrupted sweep: finished trials are kept, the rest continue "
        "(a grid without Tune's state of it here goes on from its unfinished results file)",
    )
    w.add_argument(
        "--results",
        action="store_true",
        help="also write results/EXPERIMENT/trials.json (per-trial returns, curves, weights; small, to commit), again after each trial that finishes (marked incomplete until the sweep ends)",
    )
    w.add_argument("--json", action="store_true", help="print one JSON object on stdout (progress lines go to stderr)")

    r = sub.add_parser("report", help="markdown report with tables and plots of a sweep, from MLflow or a results file")
    r.add_argument(
        "experiment",
        nargs="+",
        help="the sweep's experiment name (its spec's `experiment`), or a results folder or file "
        "(results/EXPERIMENT, written by `harness sweep --results`: no MLflow store needed); several are pooled",
    )
    r.add_argument(
        "--out", help="folder for report.md and the PNGs (default: reports/EXPERIMENT under the harness home)"
    )
    r.add_argument("--run-id", type=_run_id, help="the analysis run to report (default: the experiment's latest)")
    r.add_argument(
        "--reference",
        choices=sorted(METHODS),
        help="the method compared with every other (default: ours, else ours-tuned, else ours-paper, else oracle)",
    )
    r.add_argument(
        "--json", action="store_true", help="print one JSON object (the trials, the summary, the files written)"
    )

    u = sub.add_parser("ui", help="open the MLflow UI on 127.0.0.1")
    u.add_argument("--port", type=_port, default=5000, help="port on 127.0.0.1")
    _add_verbosity(p)
    return p


def _setting(name: str) -> Any:
    """The named setting, or a UsageError listing the known ones."""
    from envs import get_setting

    try:
        return get_setting(name)
    except KeyError as exc:
        raise UsageError(str(exc.args[0])) from None


def _drop_none(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if v is not None}


def cmd_settings(args: argparse.Namespace) -> int:
    from algos.presets import options_of
    from envs import SETTINGS

    described = []
    for setting in SETTINGS.values():
        presets = options_of(setting.name)
        described.append(
            {
                **setting.describe(),
                **{
                    kind: {"options": fragment.options(), "reason": fragment.reason, "evidence": fragment.evidence}
                    for kind, fragment in (
                        ("budget", presets.budget),
                        ("label_free", presets.label_free),
                        ("tuned", presets.tuned),
                    )
                },
            }
        )
    if args.json:
        print(json.dumps(described, indent=2))
        return 0
    for s in described:
        print(f"{s['name']}  (env {s['env']}, imitator {s['imitator']['gym_id']})")
        for d in s["demonstrators"]:
            label = "feasible" if d["feasible"] else "infeasible"
            print(f"    {d['name']:<13} {d['gym_id']:<32} {d['count']:>4} demonstrations  {label}")
    return 0


def cmd_demos(args: argparse.Namespace) -> int:
    commands = {"import": cmd_demos_import, "list": cmd_demos_list, "build": cmd_demos_build}
    return commands[args.demos_command](args)


def cmd_demos_list(args: argparse.Namespace) -> int:
    from envs import SETTINGS
    from harness import paths
    from harness.demos import return_rows, return_table
    from harness.expert_training import experts_dir

    names = list(SETTINGS) if args.settings in ([], ["all"]) else args.settings
    settings = [_setting(n) for n in names]
    if args.draw < 0:
        raise UsageError(f"--draw must be >= 0, got {args.draw}")
    rows = return_rows(settings, paths.data_dir(), args.draw, experts_dir())
    if not any(r["built"] for r in rows):
        draw, flag = (f" (draw {args.draw})", f" --draw {args.draw}") if args.draw else ("", "")
        raise UsageError(
            f"no demonstrations{draw} of {', '.join(names)} in {paths.data_dir()} "
            f"(run `harness demos build {' '.join(names)}{flag}`)"
        )
    if args.json:  # each file relative to the data folder, so that the rows can be committed as they are
        print(json.dumps([{k: v for k, v in r.items() if k != "path"} for r in rows], indent=1))
    else:
        print(return_table(rows))
    return 0


def cmd_demos_import(args: argparse.Namespace) -> int:
    from algos.minari_io import from_minari
    from algos.pipeline import demonstration_path
    from envs.physics import get_state
    from harness import paths

    setting = _setting(args.setting)
    try:
        d = setting.demonstrator(args.demonstrator)
    except KeyError as exc:
        raise UsageError(str(exc.args[0])) from None
    env = d.variant.make()
    env.reset(seed=0)
    ds = from_minari(args.path, setting.name, d.name, d.variant.gym_id, len(get_state(env)), args.obs_is_state)
    if ds.obs_dim != env.observation_space.shape[0]:
        raise UsageError(
            f"Minari dataset {args.path} has observations of width {ds.obs_dim}, {d.variant.gym_id} has "
            f"{env.observation_space.shape[0]}"
        )
    out = demonstration_path(paths.data_dir(), setting.name, d.name)
    ds.save(out)
    if args.json:
        print(
            json.dumps(
                {
                    "setting": setting.name,
                    "demonstrator": d.name,
                    "demonstrations": len(ds),
                    "source": str(args.path),
                    "path": str(out),
                }
            )
        )
    else:
        print(f"{d.name}: {len(ds)} demonstrations from {args.path} -> {out}")
    return 0


def cmd_demos_build(args: argparse.Namespace) -> int:
    import time

    from tqdm import tqdm

    from algos.experts import POLICY_FILE
    from envs import SETTINGS
    from harness import paths
    from harness.demos import build_many, return_rows, return_table
    from harness.expert_training import experts_dir
    from harness.sweep import init_ray

    names = list(SETTINGS) if args.settings == ["all"] else args.settings
    settings = [_setting(n) for n in names]
    if args.count is not None and args.count < 1:
        raise UsageError(f"--count must be >= 1, got {args.count}")
    if args.draw < 0:
        raise UsageError(f"--draw must be >= 0, got {args.draw}")
    for s in settings:
        for d in s.demonstrators:
            if "route" not in d.expert and not (experts_dir() / d.variant.name / POLICY_FILE).is_file():
                committed = paths.CHECKOUT / "experts"
                hint = (
                    f"HARNESS_HOME is set, so the checkout's committed experts are not read: copy "
                    f"{committed} into it, or run `harness experts train {s.name}`"
                    if (committed / d.variant.name / POLICY_FILE).is_file() and paths.CHECKOUT != paths.ROOT
                    else f"run `harness experts train {s.name}`"
                )
                raise UsageError(f"no expert for {d.variant.name} in {experts_dir()} ({hint})")
    started = time.perf_counter()
    total = sum(len(s.demonstrators) for s in settings)
    with contextlib.redirect_stdout(sys.stderr) if args.json else contextlib.nullcontext():
        init_ray(None)
        with tqdm(total=total, desc="demonstrators", unit="file", disable=console.bar_disabled()) as bar:

            def done(setting: str, demonstrator: str, path: Path) -> None:
                bar.update(1)
                console.info(f"{setting}/{demonstrator}: {path}")

            build_many(settings, paths.data_dir(), experts_dir(), args.count, on_done=done, draw=args.draw)
        console.info(f"\nbuilt {total} demonstrators in {time.perf_counter() - started:.0f} s\n")
    rows = return_rows(settings, paths.data_dir(), args.draw, experts_dir())
    print(json.dumps(rows) if args.json else return_table(rows))
    return 0


def cmd_experts(args: argparse.Namespace) -> int:
    from harness.expert_training import continuation_problems, expert_rows, table, train_all, variants_of
    from harness.sweep import init_ray

    for name in args.settings:
        _setting(name)
    vs = variants_of(args.settings or None)
    if getattr(args, "variant", None):
        known = {v.name: v for v in vs}
        unknown = [n for n in args.variant if n not in known]
        if unknown:
            raise UsageError(f"unknown variant {unknown[0]!r} (known: {', '.join(known)})")
        vs = [known[n] for n in args.variant]
    if args.experts_command == "list":
        print(json.dumps(expert_rows(vs)) if args.json else table(vs))
        return 0
    if not 1 <= args.steps <= MAX_COUNT:
        raise UsageError(f"--steps must be in 1..{MAX_COUNT:.0e}, got {args.steps}")
    seeds = args.seeds or [args.seed]
    for seed in seeds:
        if not 0 <= seed <= MAX_SEED:
            raise UsageError(f"a seed must be in 0..{MAX_SEED}, got {seed}")
    if len(set(seeds)) < len(seeds):
        raise UsageError(f"--seeds repeats a seed ({' '.join(map(str, seeds))}): each candidate needs its own")
    if not args.fresh and (problems := continuation_problems(vs, args.algorithm)):
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise UsageError(f"{problems[0]} with --fresh{more}")
    from tqdm import tqdm

    compare = args.seeds is not None  # --seeds: candidates, kept only if better, even for one seed
    with contextlib.redirect_stdout(sys.stderr) if args.json else contextlib.nullcontext():
        init_ray(args.address)
        with tqdm(total=len(vs) * len(seeds), desc="experts", unit="expert", disable=console.bar_disabled()) as bar:

            def done(meta: dict[str, Any]) -> None:
                bar.update(1)
                console.info(
                    f"{meta['variant']} (seed {meta['seed']}): {meta['steps']:,} steps, "
                    f"return {meta['return_mean']:.1f} +- {meta['return_std']:.1f}"
                )

            kept = train_all(
                vs,
                args.steps,
                resume=not args.fresh,
                on_done=done,
                seeds=seeds,
                candidates=compare,
                algorithm=args.algorithm,
            )
    if args.json:
        rows = expert_rows(vs)
        if compare:
            chosen = {meta["variant"]: meta["kept"] for meta in kept}
            rows = [{**r, "kept": chosen.get(r.get("variant"))} for r in rows]
        print(json.dumps(rows))
        return 0
    if compare:
        for meta in kept:
            print(f"{meta['variant']}: kept {meta['kept']}", flush=True)
    print(table(vs))
    return 0


def cmd_feasibility(args: argparse.Namespace) -> int:
    import numpy as np
    from tqdm import tqdm

    from algos.pipeline import load_demonstrations
    from algos.trial import trial_weights
    from envs import get_setting
    from harness import paths
    from harness.cache import FmdpCache
    from harness.config import make_trial_config
    from harness.stage1 import ray_scorer
    from harness.sweep import init_ray

    raw = {
        "setting": args.setting,
        "method": args.method,
        "seed": args.seed,
        "fmdp": _drop_none(
            {
                "steps": args.steps,
                "gamma_f": args.gamma_f,
                "metric": args.metric,
                "conditioning": args.conditioning,
                "time_along": args.time_along,
                "episode_end": args.episode_end,
                "rl": args.rl,
                "horizon": args.horizon,
                "rollouts": args.rollouts,
                "windows": args.windows,
            }
        ),
        "weights": _drop_none({"sigma": args.sigma, "distance": args.distance}),
    }
    if args.percentage is not None:
        raw["demo_percentage"] = args.percentage
    if args.draw is not None:
        raw["demo_draw"] = args.draw
    cfg = make_trial_config(raw)
    setting = get_setting(cfg.setting)
    full = load_demonstrations(setting, paths.data_dir(), draw=cfg.demo_draw)
    bar = tqdm(
        total=len(full),
        desc=f"f-MDPs of {cfg.setting}",
        unit="demonstrator",
        disable=True if args.json else console.bar_disabled(),
    )
    cache = None if args.no_cache else FmdpCache(paths.fmdp_cache_dir())
    # Ray starts only if an f-MDP is not in the cache: re-weighing cached f-MDPs takes seconds
    tw = trial_weights(cfg, full, ray_scorer(cache, progress=lambda n: bar.update(1), start_ray=lambda: init_ray(None)))
    bar.close()
    assert tw.distances is not None and tw.stage1 is not None  # an f-MDP method (the parser's choices)
    scores, results, weights = tw.distances, tw.stage1, tw.weights
    out: dict[str, Any] = {
        "setting": cfg.setting,
        "seed": cfg.seed,
        "fmdp": cfg.fmdp.model_dump(mode="json"),
        "sigma": cfg.weights.sigma,
        "distance": cfg.weights.distance,
        "demonstrators": [
            {
                "name": n,
                "feasible": setting.demonstrator(n).feasible,
                "n_trajectories": len(scores[n]),
                "mean_weight": float(np.mean(weights[n])),
                "mean_distance": float(np.mean(scores[n])),
                "cached": not results[n].trained,
            }
            for n in scores
        ],
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{'demonstrator':<12} {'feasible':<9} {'n':>4} {'mean weight':>12} {'mean D':>9}  f-MDP")
        for d in out["demonstrators"]:
            print(
                f"{d['name']:<12} {str(d['feasible']):<9} {d['n_trajectories']:>4} "
                f"{d['mean_weight']:>12.4f} {d['mean_distance']:>9.3f}  {'cached' if d['cached'] else 'trained'}"
            )
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from algos.experts import imitator_ceiling
    from envs import get_setting
    from harness import paths
    from harness.config import Resources, make_trial_config
    from harness.expert_training import experts_dir
    from harness.results import ENV_STEPS, EVAL_RETURN, TrialResult
    from harness.stage1 import actors_for
    from harness.sweep import init_ray
    from harness.trial import run_trial

    raw = {
        "setting": args.setting,
        "method": args.method,
        "seed": args.seed,
        **_drop_none({"imitation": args.imitation}),
        "gaifo": _drop_none({"backbone": args.backbone}),
        "fmdp": _drop_none({"steps": args.fmdp_steps}),
        "demo_draw": args.draw,
    }
    cfg = make_trial_config(raw)
    if args.steps is not None:  # stage 2's budget, in its own unit
        field = {"goal_vae": "iterations", "dcc": "epochs"}.get(cfg.imitation, "steps")
        cfg = make_trial_config({**raw, cfg.imitation: {**raw.get(cfg.imitation, {}), field: args.steps}})
    resources = Resources()
    if METHODS[cfg.method].uses_fmdp:  # stage 1's actors: a CPU each, as many as the cluster's CPUs hold
        init_ray(None)
        n = actors_for(len(get_setting(cfg.setting).demonstrators), 1.0, None)
        resources = Resources(actor_cpus=1.0, max_actors=n)
    bar = tqdm(
        total=cfg.stage2_steps, desc=f"{cfg.method} on {cfg.setting}", unit="step", disable=console.bar_disabled()
    )

    def report(r: dict[str, Any]) -> None:
        bar.update(r[ENV_STEPS] - bar.n)
        bar.set_postfix(ret=f"{r[EVAL_RETURN]:.2f}")

    result = TrialResult.from_metrics(run_trial(cfg, paths.data_dir(), resources, report, paths.fmdp_cache_dir()))
    bar.close()
    out = {
        "method": cfg.method,
        "setting": cfg.setting,
        "seed": cfg.seed,
        "imitation": cfg.imitation,
        "backbone": cfg.gaifo.backbone,
        "demo_draw": cfg.demo_draw,
        "expected_return": result.final_return,
        "success_rate": result.final_success,
        "ceiling": imitator_ceiling(get_setting(cfg.setting), experts_dir()),
        "best_return": result.best_return,
        "env_steps": result.env_steps,
        "mean_weights": result.mean_weights,
        "curve": result.curve,
    }
    if args.json:
        print(json.dumps(out))
    else:
        ceiling = "" if out["ceiling"] is None else f"; the imitator's ceiling {out['ceiling']:.3f}"
        success = "" if result.final_success is None else f", success rate {result.final_success:.2f}"
        print(
            f"expected return {out['expected_return']:.3f} (best {out['best_return']:.3f}){success} "
            f"after {out['env_steps']} steps{ceiling}"
        )
    return 0


def _print_sweep(spec_name: str, table: str) -> None:
    from harness import paths

    print(f"\nExperiment {spec_name!r}\n")
    print(table)
    from harness.tracking import client

    exp = client().get_experiment_by_name(spec_name)
    print("\nOpen these runs in the MLflow UI:")
    print(
        f"    harness ui      # or: mlflow ui --backend-store-uri {paths.redacted(paths.tracking_uri())} --host 127.0.0.1"
    )
    if exp is not None:
        print(f"    then http://127.0.0.1:5000/{runs_page(exp.experiment_id)}")


def runs_page(experiment_id: str) -> str:
    """The UI's page of an experiment's runs, in chart view (MLflow 3's UI otherwise opens an
    experiment on its GenAI overview in a browser that never chose "Model training")."""
    return f"#/experiments/{experiment_id}/runs?compareRunsMode=CHART"


def _sweep_and_print(spec: Any, args: argparse.Namespace, **kwargs: Any) -> int:
    """Run a sweep, then print its table (or, with --json, one JSON object on stdout while the
    progress lines go to stderr)."""

    from harness.results import finite, record_summary
    from harness.sweep import run_sweep

    with contextlib.redirect_stdout(sys.stderr) if args.json else contextlib.nullcontext():
        outcomes, metrics, table = run_sweep(spec, **kwargs)
    if args.json:
        out = {
            "experiment": spec.experiment,
            "trials": [record_summary(o) for o in outcomes],
            "summary": finite(metrics),
            "table": table,
        }
        print(json.dumps(out))
        return 0
    _print_sweep(spec.experiment, table)
    if kwargs.get("write_results"):
        print(
            f"Per-trial results: results/{spec.experiment}/trials.json"
            if outcomes
            else f"No trial finished: results/{spec.experiment}/ is left as it was"
        )
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from harness.config import load_sweep_spec

    spec = load_sweep_spec(args.spec)
    if args.profile:
        spec = spec.with_profile(args.profile)
    try:
        return _sweep_and_print(spec, args, address=args.address, resume=args.resume, write_results=args.results)
    except SweepStopped as exc:
        again = ["harness", "sweep", args.spec, *(["--profile", args.profile] if args.profile else [])]
        again += [*(["--address", args.address] if args.address else []), *(["--results"] if args.results else [])]
        kept = (
            f"; results/{spec.experiment}/trials.json holds the finished ones" if args.results and exc.finished else ""
        )
        print(f"harness: {exc}{kept}; `{shlex.join([*again, '--resume'])}` goes on", file=sys.stderr)
        return 128 + signal.SIGINT


def cmd_demo(args: argparse.Namespace) -> int:
    from harness.config import sweep_spec_from_dict

    return _sweep_and_print(sweep_spec_from_dict(DEMO_SPEC, "embedded demo spec"), args)


def cmd_report(args: argparse.Namespace) -> int:
    from harness import paths
    from harness.report import build_report, write_report

    if args.out and (problem := paths.folder_problem(Path(args.out))):
        raise UsageError(f"--out {args.out} {problem}")
    report = build_report(args.experiment, args.run_id, args.reference)
    out = Path(args.out) if args.out else paths.ROOT / "reports" / report.experiment.replace(" + ", "+")
    written = write_report(report, out)
    if args.json:
        from harness.analysis import summarise
        from harness.results import finite, record_summary

        summary = finite(summarise(report.runs, args.reference)[0]) if report.runs else {}
        trials = [record_summary(r) for r in report.runs]
        files = [str(p) for p in written]
        print(
            json.dumps(
                {
                    "experiment": report.experiment,
                    "parent_run_id": report.parent_run_id,
                    "trials": trials,
                    "summary": summary,
                    "ceilings": report.ceilings,
                    "written": files,
                }
            )
        )
        return 0
    print(report.markdown)
    logged = f"; also in MLflow run {report.parent_run_id} under report/" if report.parent_run_id else ""
    if report.unfinished and report.parent_run_id is not None:
        logged = "; not logged in MLflow, its sweep has not finished (report again when it has)"
    print(f"\nWrote {', '.join(str(p) for p in written)}{logged}")
    return 0


def cmd_ui(args: argparse.Namespace) -> int:
    import subprocess

    from harness import paths

    paths.check_tracking_store(reading=True)
    cmd = [
        sys.executable,
        "-m",
        "mlflow",
        "ui",
        "--backend-store-uri",
        paths.tracking_uri(),
        "--default-artifact-root",
        paths.artifact_root(),
        "--host",
        "127.0.0.1",
        "--port",
        str(args.port),
        "--workers",  # one user on 127.0.0.1: one server process, not MLflow's four
        "1",
    ]
    print(f"MLflow UI on http://127.0.0.1:{args.port} (Ctrl-C stops it)")
    if paths.has_store():
        from harness.tracking import client

        for exp in client().search_experiments():
            if exp.name != "Default":
                print(f"    {exp.name}: http://127.0.0.1:{args.port}/{runs_page(exp.experiment_id)}")
    sys.stdout.flush()
    return _serve_until_stopped(subprocess.Popen(cmd, start_new_session=True))


class _Stopped(Exception):
    """A SIGTERM or SIGHUP reached ``harness ui``."""


def _serve_until_stopped(server: Any) -> int:
    """Wait on the MLflow server, which runs in a process group of its own; Ctrl-C, SIGTERM or
    SIGHUP to ``harness ui`` stop that whole group (MLflow's server and its worker), so none
    outlives the command. Returns the server's exit code, or 128 + the signal's number."""
    import os
    import subprocess

    def stopped(signum: int, frame: Any) -> None:
        raise _Stopped(signum)

    previous = {sig: signal.signal(sig, stopped) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        return int(server.wait())
    except (KeyboardInterrupt, _Stopped) as exc:
        for sig, timeout in ((signal.SIGTERM, 15), (signal.SIGKILL, 5)):
            try:
                os.killpg(server.pid, sig)
                server.wait(timeout=timeout)
                break
            except ProcessLookupError:
                break
            except subprocess.TimeoutExpired:
                continue
        return 128 + (exc.args[0] if isinstance(exc, _Stopped) else signal.SIGINT)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


COMMANDS = {
    "demo": cmd_demo,
    "settings": cmd_settings,
    "demos": cmd_demos,
    "experts": cmd_experts,
    "feasibility": cmd_feasibility,
    "train": cmd_train,
    "sweep": cmd_sweep,
    "report": cmd_report,
    "ui": cmd_ui,
}


OWN_OUTPUT = {"sweep", "demo", "ui"}
"""Commands that route the libraries' output themselves (a sweep's log file; the UI's server)."""


def _run(args: argparse.Namespace) -> int:
    if args.command in OWN_OUTPUT:
        return COMMANDS[args.command](args)
    with console.library_output(args.command, capture_stdout=False) as (log, _):
        code = COMMANDS[args.command](args)
    if log is not None and log.exists() and console.verbosity() >= console.NORMAL:
        print(f"harness: Ray's and MLflow's output of this command: {log}", file=sys.stderr)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        from harness import paths

        console.set_verbosity(console.QUIET if args.quiet else console.VERBOSE if args.verbose else console.NORMAL)
        paths.check_home()
        return _run(args)
    except (UsageError, DemonstrationError) as exc:
        print(f"harness: error: {exc}", file=sys.stderr)
        return 2
    except SweepStopped as exc:  # harness demo's (harness sweep says how to go on)
        print(f"harness: {exc}", file=sys.stderr)
        return 128 + signal.SIGINT
    except KeyboardInterrupt:  # a second Ctrl-C, or one outside a sweep's trials: no traceback
        print("harness: stopped (Ctrl-C)", file=sys.stderr)
        return 128 + signal.SIGINT
    except BrokenPipeError:  # the reader closed the pipe (``harness settings | head``): not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # Python's flush at exit would raise again
        return 0


if __name__ == "__main__":
    sys.exit(main())
