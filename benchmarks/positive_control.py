"""The positive control: a rule that picks a setting's stage-1 options without feasibility labels.

The imitator's own expert, rolled out in the imitator's own dynamics, makes trajectories that are
feasible by construction. A feasibility score worth trusting must weigh them at least as high as
the best demonstrators, so each candidate set of stage-1 options is scored by where this control
lands among the demonstrators: its rank (how many demonstrators have a higher mean weight than
the control; 0 is best), then the share of all demonstrations weighted above the control's median
weight, then how consistently each demonstrator's demonstrations score (the intraclass correlation
of the log of the score the weights decrease with, D or D / E, grouped by demonstrator: one robot,
one feasibility). No demonstrator's feasibility label is read. The rule: the candidate with the lowest mean rank over the seeds, then the lowest mean
share, then the highest mean consistency; a tie keeps the first candidate listed (the paper's
options). Run it on seeds that no result reports (the default, 0-4: the
choosing seeds; stage-2 results report 100 and up), then freeze the winner as the setting's
``label_free`` options (``algos/presets.py``) before evaluating it.

    .venv/bin/python benchmarks/positive_control.py --setting pointmass \\
        [--candidates paper='{}' gamma0.99='{"fmdp": {"gamma_f": 0.99}}'] [--seeds 0 1 2 3 4]
        [--control-count N] [--negative-control] [--json-out FILE]

With ``--negative-control`` the imitator's own trajectories at twice their pace
(``algos.pipeline.paced_demonstrations``) are scored too, and each row records where they land
(``negative_rank``: how many demonstrators score a higher D, 0 best): a diagnostic beside the rule,
which it does not enter (the rule's weights are computed without it).

A candidate is ``LABEL=JSON``: ``fmdp`` and ``weights`` sections over the setting's defaults and
the paper's stage-1 options. The control is an extra "demonstrator" with its own f-MDP, trained
and scored exactly as the others (same budget, same cache). The labels are printed beside the
result for the reader, after the choice, and do not enter it.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np
import torch

from algos.feasibility import choose_by_control, control_position, demonstrator_consistency, negative_position
from algos.pipeline import (
    CONTROL,
    PACED,
    demonstrator_weights,
    excursions_for,
    imitator_demonstrations,
    load_demonstrations,
    paced_demonstrations,
    relative_distances,
)
from envs import SETTINGS, get_setting
from harness import paths
from harness.cache import FmdpCache
from harness.config import make_trial_config
from harness.expert_training import experts_dir
from harness.provenance import content_digests, write_benchmark_result
from harness.stage1 import score_all
from harness.sweep import init_ray


def run(
    setting_name: str, label: str, options: dict[str, Any], seed: int, control_count: int, negative: bool = False
) -> dict[str, Any]:
    setting = get_setting(setting_name)
    cfg = make_trial_config({"setting": setting_name, "method": "ours-paper", "seed": seed, **options})
    built = load_demonstrations(setting, paths.data_dir())
    demos = dict(built)
    demos[CONTROL] = imitator_demonstrations(setting, control_count, experts_dir())
    scored = dict(demos)
    if negative:
        scored[PACED] = paced_demonstrations(demos[CONTROL], setting)
    t0 = time.perf_counter()
    results = score_all(
        setting_name, scored, cfg.fmdp, seed, cache=FmdpCache(paths.fmdp_cache_dir()), start_ray=lambda: init_ray(None)
    )
    # the rule's numbers come from the demonstrators and the positive control alone, so that the
    # negative control (a diagnostic) changes neither C, nor the adaptive sigma, nor the choice
    distances = {n: results[n].scores.distances for n in demos}
    excursions = excursions_for(setting, scored, cfg.fmdp, cfg.weights)  # None unless D / E is weighed
    mine = None if excursions is None else {n: excursions[n] for n in demos}
    weights = demonstrator_weights(distances, cfg.weights, mine)
    rank, share = control_position(weights, CONTROL)
    row: dict[str, Any] = {
        "setting": setting_name,
        "candidate": label,
        "options": options,
        "seed": seed,
        "demonstrations_sha256": content_digests(built),
        "control_rank": rank,
        "control_share_above": share,
        # of the score the weights decrease with: D, or D / E where the candidate weighs D / E
        "consistency": demonstrator_consistency(distances if mine is None else relative_distances(distances, mine)),
        "consistency_of": "D" if mine is None else "D / E",
        "mean_weight": {n: float(np.mean(w)) for n, w in weights.items()},
        "mean_distance": {n: float(np.mean(d)) for n, d in distances.items()},
    }
    if negative:
        # by the score the weights decrease with (D, or D / E), over the demonstrators and the negative
        others = {n: results[n].scores.distances for n in scored if n != CONTROL}
        if excursions is not None:
            others = relative_distances(others, {n: excursions[n] for n in others})
        row["negative_rank"], row["negative_share_above"] = negative_position(others, PACED)
        row["mean_distance"][PACED] = float(np.mean(results[PACED].scores.distances))
    row["seconds"] = time.perf_counter() - t0
    return row


def table(rows: list[dict[str, Any]], chosen: str) -> str:
    setting = get_setting(rows[0]["setting"])
    names = [d.name for d in setting.demonstrators] + [CONTROL]
    star = {d.name: "*" if d.feasible else "" for d in setting.demonstrators} | {CONTROL: " (control)"}
    lines = [
        "| candidate | seed | control rank | share above the control | consistency | negative control: rank, "
        "share above it | mean weight per demonstrator (* labelled feasible: shown, not used) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        w = " / ".join(f"{n}{star[n]} {r['mean_weight'][n]:.3g}" for n in names)
        consistency = f"{r['consistency']:.3f}" if "consistency" in r else "-"
        negative = f"{r['negative_rank']}, {r['negative_share_above']:.2f}" if "negative_rank" in r else "-"
        lines.append(
            f"| {r['candidate']} | {r['seed']} | {r['control_rank']} | {r['control_share_above']:.2f} | "
            f"{consistency} | {negative} | {w} |"
        )
    lines.append("")
    for label in dict.fromkeys(r["candidate"] for r in rows):
        mine = [r for r in rows if r["candidate"] == label]
        lines.append(
            f"- {label}: mean rank {np.mean([r['control_rank'] for r in mine]):.2f}, mean share above "
            f"{np.mean([r['control_share_above'] for r in mine]):.3f}"
            + (
                f", mean consistency {np.mean([r['consistency'] for r in mine]):.3f}"
                if "consistency" in mine[0]
                else ""
            )
            + (
                f", negative control's mean rank {np.mean([r['negative_rank'] for r in mine]):.2f} (not in the rule)"
                if "negative_rank" in mine[0]
                else ""
            )
            + (" **(chosen)**" if label == chosen else "")
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--setting", default="pointmass", choices=list(SETTINGS))
    ap.add_argument(
        "--candidates",
        nargs="+",
        default=["paper={}", 'gamma0.99={"fmdp": {"gamma_f": 0.99}}'],
        metavar="LABEL=JSON",
    )
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    ap.add_argument(
        "--control-count", type=int, help="control trajectories (default: the scarcest demonstrator's count)"
    )
    ap.add_argument(
        "--negative-control",
        action="store_true",
        help="also score the imitator's own trajectories at twice their pace (a diagnostic: not in the rule)",
    )
    ap.add_argument("--json-out", help="also write the rows and the choice to this file")
    args = ap.parse_args()
    torch.set_num_threads(1)
    setting = get_setting(args.setting)
    count = args.control_count or min(d.count for d in setting.demonstrators)
    candidates = {}
    for item in args.candidates:
        label, _, body = item.partition("=")
        candidates[label] = json.loads(body or "{}")
    rows = []
    for label, options in candidates.items():
        for seed in args.seeds:
            row = run(args.setting, label, options, seed, count, args.negative_control)
            rows.append(row)
            print(json.dumps(row), flush=True)
    chosen = choose_by_control(rows, list(candidates))
    print(f"\n{args.setting}, control: {count} trajectories of the imitator's own expert\n")
    print(table(rows, chosen))
    if args.json_out:
        write_benchmark_result(
            args.json_out, {"setting": args.setting, "control_count": count, "chosen": chosen, "rows": rows}
        )


if __name__ == "__main__":
    main()
