"""Stage 1 on the MuJoCo settings: does the f-MDP rank demonstrators i and ii above iii and iv?

For every setting and seed, trains one f-MDP per demonstrator (4 Ray actors on the local 2 CPUs)
on the full demonstration sets, scores every demonstration and prints the mean weight and mean D
of each demonstrator, and the share of p_w (the pair distribution Stage 2 samples from) that falls
on the feasible demonstrators, under the paper's sigma 5 and under the adaptive rule; and the same
for D / E (``weights.distance: relative``, E how far each demonstration moves from its start),
under the adaptive rule. ``--vary``
reruns one setting with other budgets, conditionings or metrics.
Trained f-MDPs go to the cache (HARNESS_FMDP_CACHE or the artifact store), so a rerun or an
interrupted run continues where it was. Usage:

    .venv/bin/python benchmarks/feasibility_ranking.py [--settings swimmer hopper ...]
        [--seeds 0 1 2] [--steps 100000] [--vary budget conditioning metric --vary-setting hopper]
        [--out results.jsonl]
    .venv/bin/python benchmarks/feasibility_ranking.py --report results.jsonl [more.jsonl ...]   # markdown table
    .venv/bin/python benchmarks/feasibility_ranking.py --demo-stats [--json-out F]   # returns, speed per demonstrator

Needs ``harness demos build all`` first.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np
import torch
import yaml

from algos.config import WeightConfig
from algos.fmdp import excursions
from algos.pipeline import demonstrator_weights, load_demonstrations, relative_distances
from envs import MUJOCO_SETTINGS, SETTINGS, get_setting
from harness import paths
from harness.cache import FmdpCache
from harness.config import make_trial_config
from harness.provenance import benchmark_command, build_id, content_digests, process_commit, write_benchmark_result
from harness.stage1 import score_all
from harness.sweep import init_ray

VARIATIONS: dict[str, list[dict[str, Any]]] = {
    "budget": [{"steps": 25_000}, {"steps": 50_000}],
    "conditioning": [{"conditioning": "next"}, {"conditioning": "time"}],
    "metric": [{"metric": "l1"}, {"metric": "cosine"}],
}


def feasible_share(weights: dict[str, np.ndarray], demos: dict[str, Any], feasible: set[str]) -> float:
    """Share of p_w's mass on the feasible demonstrators: each pair carries its trajectory's weight."""
    mass = {n: float(np.dot(weights[n], [len(t) for t in demos[n].trajectories])) for n in demos}
    return sum(mass[n] for n in feasible) / sum(mass.values())


def run_one(
    setting_name: str, seed: int, fmdp: dict[str, Any], cache: FmdpCache, method: str = "ours", draw: int = 0
) -> dict[str, Any]:
    setting = get_setting(setting_name)
    raw = {"setting": setting_name, "method": method, "seed": seed, "fmdp": fmdp, "demo_draw": draw}
    cfg = make_trial_config(raw)
    demos = load_demonstrations(setting, paths.data_dir(), cfg.demo_percentage, seed, draw=draw)
    t0 = time.perf_counter()
    results = score_all(setting_name, demos, cfg.fmdp, seed, cache=cache, start_ray=lambda: init_ray(None))
    seconds = time.perf_counter() - t0
    distances = {n: r.scores.distances for n, r in results.items()}
    # the paper's sigma 5 whatever the setting's default (positions-only settings default to the
    # adaptive sigma), so the recorded tables stay comparable across settings and commits
    weights = demonstrator_weights(distances, WeightConfig())
    adaptive = demonstrator_weights(distances, WeightConfig(sigma="adaptive"))
    exc = {n: excursions(setting.imitator.make, demos[n], cfg.fmdp) for n in demos}
    relative = demonstrator_weights(distances, WeightConfig(sigma="adaptive", distance="relative"), exc)
    rel_d = relative_distances(distances, exc)
    feasible = {n for n in demos if setting.demonstrator(n).feasible}
    rows = {
        n: {
            "feasible": setting.demonstrator(n).feasible,
            "n": len(demos[n]),
            "mean_weight": float(np.mean(weights[n])),
            "mean_distance": float(np.mean(results[n].scores.distances)),
            "mean_relative": float(np.mean(rel_d[n])),
            "mean_weight_relative": float(np.mean(relative[n])),
            "trained": results[n].trained,
        }
        for n in demos
    }
    feas = [r for r in rows.values() if r["feasible"]]
    infeas = [r for r in rows.values() if not r["feasible"]]
    return {
        "setting": setting_name,
        "method": method,
        "draw": draw,
        "seed": seed,
        "fmdp": fmdp,
        "horizon": cfg.fmdp.horizon_steps(1000),
        "seconds": seconds,
        "demonstrations_sha256": content_digests(demos),
        "git_commit": process_commit(),
        "command": benchmark_command(),
        "demonstrators": rows,
        "ranked_by_weight": min(r["mean_weight"] for r in feas) > max(r["mean_weight"] for r in infeas),
        "ranked_by_distance": max(r["mean_distance"] for r in feas) < min(r["mean_distance"] for r in infeas),
        "sigma": WeightConfig().sigma,
        "feasible_share": feasible_share(weights, demos, feasible),
        "feasible_share_adaptive": feasible_share(adaptive, demos, feasible),
        "ranked_relative": min(r["mean_weight_relative"] for r in feas)
        > max(r["mean_weight_relative"] for r in infeas),
        "feasible_share_relative": feasible_share(relative, demos, feasible),
    }


def report(*paths_: str) -> str:
    """Markdown: per setting, method, demonstration draw, build of the demonstrations and f-MDP
    options, mean weight (and D) of each demonstrator over seeds, from the rows of every file in
    ``paths_`` (rows written before the method, the draw or the demonstrations' digests were
    recorded: '-'). Rows of two builds of the same demonstrations are never pooled."""
    rows = [json.loads(line) for path in paths_ for line in open(path) if line.strip()]
    groups: dict[tuple[str, str, str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        build = build_id(r["demonstrations_sha256"]) if "demonstrations_sha256" in r else "-"
        fmdp = json.dumps(r["fmdp"], sort_keys=True)
        key = (r["setting"], str(r.get("method", "-")), str(r.get("draw", "-")), build, fmdp)
        groups.setdefault(key, []).append(r)
    out = []
    for (setting, method, draw, build, fmdp), rs in groups.items():
        names = list(rs[0]["demonstrators"])
        ok = sum(r["ranked_by_weight"] for r in rs)
        cells = []
        for n in names:
            w = [r["demonstrators"][n]["mean_weight"] for r in rs]
            d = [r["demonstrators"][n]["mean_distance"] for r in rs]
            star = "*" if rs[0]["demonstrators"][n]["feasible"] else ""
            cells.append(f"{n}{star} {np.mean(w):.3g} (D {np.mean(d):.3g})")
        opts = ", ".join(f"{k} {v}" for k, v in json.loads(fmdp).items())
        if all("feasible_share" in r for r in rs):
            share = (
                f"{np.mean([r['feasible_share'] for r in rs]):.2f} / "
                f"{np.mean([r['feasible_share_adaptive'] for r in rs]):.2f}"
            )
        else:  # rows written before the share was recorded
            share = "-"
        if all("ranked_relative" in r for r in rs):
            rel = " / ".join(f"{np.mean([r['demonstrators'][n]['mean_relative'] for r in rs]):.2f}" for n in names)
            rel += (
                f": {sum(r['ranked_relative'] for r in rs)} of {len(rs)}, "
                f"p_w {np.mean([r['feasible_share_relative'] for r in rs]):.2f}"
            )
        else:  # rows written before D / E was recorded
            rel = "-"
        out.append(
            f"| {setting} | {method} | {draw} | {build} | {opts} | {' / '.join(cells)} | {ok} of {len(rs)} ({', '.join(str(r['seed']) for r in rs)}) "
            f"| {share} | {rel} |"
        )
    head = (
        "| setting | method | draw | build | f-MDP options | mean weight (mean D) per demonstrator, * = i, ii | "
        "seeds ranked i, ii > iii, iv | p_w on i, ii: sigma 5 / adaptive | mean D / E per demonstrator: seeds ranked, "
        "p_w on i, ii (adaptive sigma) |\n|---|---|---|---|---|---|---|---|---|"
    )
    return head + "\n" + "\n".join(out)


def demonstration_stats(settings: list[str], steps: int = 66, first: int = 50) -> list[dict[str, Any]]:
    """Per demonstrator, the mean return and how fast its demonstrations move (the mean l2 change
    of the observation per step over the first ``steps``), over its first ``first``; with the
    digest of its demonstrations."""
    rows = []
    for name in settings:
        setting = get_setting(name)
        demos = load_demonstrations(setting, paths.data_dir())
        digests = content_digests(demos)
        for n, ds in demos.items():
            trs = ds.trajectories[:first]
            move = np.mean([np.linalg.norm(np.diff(t.observations[: steps + 1], axis=0), axis=1).mean() for t in trs])
            rows.append(
                {
                    "setting": name,
                    "demonstrator": n,
                    "feasible": setting.demonstrator(n).feasible,
                    "demonstrations": len(trs),
                    "steps": steps,
                    "mean_return": float(np.mean([t.ret for t in trs])),
                    "mean_observation_change": float(move),
                    "demonstrations_sha256": digests[n],
                }
            )
    return rows


def demonstration_stats_table(rows: list[dict[str, Any]]) -> str:
    lines = ["| setting | demonstrator | mean return | mean observation change per step |", "|---|---|---|---|"]
    for r in rows:
        star = "*" if r["feasible"] else ""
        lines.append(
            f"| {r['setting']} | {r['demonstrator']}{star} | {r['mean_return']:.0f} | {r['mean_observation_change']:.2f} |"
        )
    return "\n".join(lines)


def main() -> None:
    if len(sys.argv) >= 3 and sys.argv[1] == "--report":
        print(report(*sys.argv[2:]))
        return
    if len(sys.argv) >= 2 and sys.argv[1] == "--demo-stats":
        sp = argparse.ArgumentParser(prog="feasibility_ranking.py --demo-stats")
        sp.add_argument("--json-out", help="also write the rows to this file")
        stats_args = sp.parse_args(sys.argv[2:])
        rows = demonstration_stats([s.name for s in MUJOCO_SETTINGS])
        print(demonstration_stats_table(rows))
        if stats_args.json_out:
            write_benchmark_result(stats_args.json_out, rows)
            print(f"wrote {stats_args.json_out}")
        return
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--settings", nargs="+", default=[s.name for s in MUJOCO_SETTINGS], choices=list(SETTINGS), metavar="SETTING"
    )
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", help="other f-MDP options (YAML values)")
    ap.add_argument("--vary", nargs="*", default=[], choices=sorted(VARIATIONS))
    ap.add_argument("--vary-setting", default="hopper", choices=list(SETTINGS))
    ap.add_argument("--skip-base", action="store_true", help="only the variations")
    ap.add_argument("--out", help="append one JSON line per run here")
    ap.add_argument(
        "--method",
        default="ours",
        choices=["ours", "ours-paper", "ours-tuned"],
        help="whose stage-1 options: ours (chosen without labels), ours-paper, ours-tuned (label-chosen)",
    )
    ap.add_argument("--draw", type=int, default=0, help="which draw of demonstrations (harness demos build --draw K)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cache = FmdpCache(paths.fmdp_cache_dir())
    base: dict[str, Any] = {"steps": args.steps}
    for item in args.set:
        field, _, value = item.partition("=")
        base[field] = yaml.safe_load(value)
    plan = [] if args.skip_base else [(s, seed, base) for s in args.settings for seed in args.seeds]
    for v in args.vary:
        plan += [(args.vary_setting, seed, {**base, **o}) for o in VARIATIONS[v] for seed in args.seeds]
    for setting_name, seed, fmdp in plan:
        row = run_one(setting_name, seed, fmdp, cache, args.method, args.draw)
        line = json.dumps(row)
        print(line, flush=True)
        if args.out:
            with open(args.out, "a") as f:
                f.write(line + "\n")
        d = row["demonstrators"]
        summary = "  ".join(
            f"{n}{'*' if r['feasible'] else ''} w={r['mean_weight']:.3g} D={r['mean_distance']:.3g}"
            for n, r in d.items()
        )
        print(
            f"# {setting_name} seed {seed} {fmdp}: {summary}  ranked={row['ranked_by_weight']} "
            f"p_w on i, ii {row['feasible_share']:.2f} (adaptive sigma {row['feasible_share_adaptive']:.2f}) "
            f"D/E ranked={row['ranked_relative']} p_w {row['feasible_share_relative']:.2f} "
            f"({row['seconds']:.0f} s)",
            file=sys.stderr,
            flush=True,
        )


if __name__ == "__main__":
    main()
