"""Does the discriminator's P(generator) on the policy's own pairs mark gail's collapses?

An off-policy GAIfO trial (the `sac` backbone) logs, between evaluations, the discriminator's
mean P(generator) on each iteration's own pairs (``disc_p_generator_on_recent``: the newest in the
replay buffer). On gail's HalfCheetah-first seeds 2 and 3 it was lower than usual at 3 of the 5
large falls of the return. That was read after the runs; this script is the test, with its rule
fixed here before the trials it is run on:

- an evaluation counts from a quarter of the trial's budget on (``--from``; before it the
  discriminator is still learning to tell the pairs apart), and a *fall* is a return lower than
  the previous evaluation's by more than a fifth of the setting's ceiling (``--fall``);
- concurrent (H1): at the evaluations that end a fall, the own-pairs P(generator) (its mean over
  the iterations since the previous evaluation) is lower than at the others; one-sided
  Mann-Whitney U over all evaluations of all the trials given;
- predictive (H2): an evaluation whose own-pairs P(generator) is in its trial's lowest tenth is
  followed by a fall within the next two evaluations (the lower of the two next returns below this
  one's by more than the fall) more often than the others; one-sided Fisher exact test on the 2x2
  table of all evaluations that have two after them.

Pooled over the trials of ``--method`` (gail, where the collapses were) in the results folders
given, each decided by its Holm-corrected p (over H1 and H2) under 0.05; trials without the
diagnostic are skipped and counted.

    .venv/bin/python benchmarks/collapse_lead.py results/FOLDER [results/FOLDER ...] \\
        [--method gail] [--json-out FILE]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from harness.analysis import holm
from harness.errors import UsageError
from harness.provenance import write_benchmark_result
from harness.results import TrialRecord, load_results

OWN = "disc_p_generator_on_recent"
FALL_SHARE = 0.2  # of the ceiling
FROM_SHARE = 0.25  # of the budget
LOW_QUANTILE = 0.1
AHEAD = 2  # evaluations


def trial_series(record: TrialRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(steps, return, own-pairs P(generator)) at the evaluations that have both, in step order;
    None where the trial logged no own-pairs diagnostic."""
    own = dict(record.training.get(OWN) or [])
    if not own:
        return None
    steps = [int(s) for s, _ in record.curve if int(s) in own]
    returns = dict((int(s), float(r)) for s, r in record.curve)
    return (
        np.array(steps),
        np.array([returns[s] for s in steps]),
        np.array([own[s] for s in steps], dtype=float),
    )


def evaluations(
    steps: np.ndarray, returns: np.ndarray, own: np.ndarray, budget: int, ceiling: float, fall: float, start: float
) -> list[dict[str, Any]]:
    """One row per evaluation from ``start`` of the budget on: whether it ends a fall, whether one
    follows within ``AHEAD`` evaluations, and whether its own-pairs P(generator) is among the
    trial's lowest tenth of these rows (the ceil(n / 10) lowest; ties in step order)."""
    keep = np.flatnonzero(steps >= start * budget)
    if keep.size == 0:
        return []
    threshold = fall * ceiling
    lowest = keep[np.argsort(own[keep], kind="stable")[: int(np.ceil(LOW_QUANTILE * keep.size))]]
    rows = []
    for i in keep:
        ahead = returns[i + 1 : i + 1 + AHEAD]
        rows.append(
            {
                "step": int(steps[i]),
                "return": float(returns[i]),
                "own_p_generator": float(own[i]),
                "ends_fall": bool(i > 0 and returns[i - 1] - returns[i] > threshold),
                "low": bool(i in lowest),
                "fall_ahead": bool(returns[i] - ahead.min() > threshold) if len(ahead) == AHEAD else None,
            }
        )
    return rows


def hypothesis_tests(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """H1's Mann-Whitney and H2's Fisher over the pooled rows."""
    at_fall = [r["own_p_generator"] for r in rows if r["ends_fall"]]
    elsewhere = [r["own_p_generator"] for r in rows if not r["ends_fall"]]
    out: dict[str, Any] = {
        "evaluations": len(rows),
        "falls": len(at_fall),
        "own_p_median_at_falls": float(np.median(at_fall)) if at_fall else None,
        "own_p_median_elsewhere": float(np.median(elsewhere)) if elsewhere else None,
        "h1_p": float(stats.mannwhitneyu(at_fall, elsewhere, alternative="less").pvalue)
        if at_fall and elsewhere
        else None,
    }
    scored = [r for r in rows if r["fall_ahead"] is not None]
    table = [
        [sum(r["low"] and r["fall_ahead"] for r in scored), sum(r["low"] and not r["fall_ahead"] for r in scored)],
        [
            sum(not r["low"] and r["fall_ahead"] for r in scored),
            sum(not r["low"] and not r["fall_ahead"] for r in scored),
        ],
    ]
    out["h2_table"] = table  # [[low & fall ahead, low & none], [other & fall ahead, other & none]]
    out["h2_p"] = float(stats.fisher_exact(table, alternative="greater").pvalue) if scored else None
    return out


def analyse(folders: list[str], method: str, fall: float, start: float) -> dict[str, Any]:
    trials: list[dict[str, Any]] = []
    skipped: list[str] = []
    pooled: list[dict[str, Any]] = []
    for folder in folders:
        header, records = load_results(folder)
        for r in records:
            if r.method != method:
                continue
            name = f"{header['experiment']}/{r.setting}/{r.method}-seed{r.seed}"
            series = trial_series(r)
            if series is None:
                skipped.append(name)
                continue
            if r.setting not in header["ceilings"]:
                raise UsageError(f"{folder} has no ceiling for {r.setting}")
            budget = int(float(r.params.get("gaifo.steps") or series[0][-1]))
            rows = evaluations(*series, budget, header["ceilings"][r.setting], fall, start)
            trials.append({"trial": name, "final_return": r.final_return, **hypothesis_tests(rows), "rows": rows})
            pooled += rows
    if not trials:
        raise UsageError(f"no {method} trial in {', '.join(folders)} logged {OWN}")
    verdict = hypothesis_tests(pooled)
    raw = {h: float("nan") if verdict[f"{h}_p"] is None else verdict[f"{h}_p"] for h in ("h1", "h2")}
    verdict["holm"] = {h: None if np.isnan(v) else v for h, v in holm(raw).items()}  # what decides
    return {
        "rule": {"method": method, "fall_share_of_ceiling": fall, "from_share_of_budget": start},
        "pooled": verdict,
        "trials": trials,
        "skipped": skipped,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folders", nargs="+", help="results folders of harness sweep --results")
    p.add_argument("--method", default="gail")
    p.add_argument("--fall", type=float, default=FALL_SHARE, help="a fall, as a share of the ceiling")
    p.add_argument("--from", dest="start", type=float, default=FROM_SHARE, help="share of the budget")
    p.add_argument("--json-out", type=Path)
    args = p.parse_args()
    try:
        body = analyse(args.folders, args.method, args.fall, args.start)
    except UsageError as exc:
        print(f"collapse_lead.py: error: {exc}", file=sys.stderr)
        sys.exit(2)

    def shown(x: float | None, form: str) -> str:
        return "n/a" if x is None else format(x, form)

    for t in (*body["trials"], {"trial": "pooled", **body["pooled"]}):
        print(
            f"{t['trial']}: {t['evaluations']} evaluations, {t['falls']} falls; own-pairs P(generator) median "
            f"{shown(t['own_p_median_at_falls'], '.3f')} at falls, {shown(t['own_p_median_elsewhere'], '.3f')} "
            f"elsewhere, H1 p = {shown(t['h1_p'], '.3g')}; H2 [[low, fall ahead / none], [others ...]] = "
            f"{t['h2_table']}, p = {shown(t['h2_p'], '.3g')}"
        )
    decides = body["pooled"]["holm"]
    print(f"pooled, Holm over H1 and H2: H1 {shown(decides['h1'], '.3g')}, H2 {shown(decides['h2'], '.3g')}")
    if body["skipped"]:
        print(f"skipped (no {OWN}): {', '.join(body['skipped'])}")
    if args.json_out:
        write_benchmark_result(args.json_out, body)


if __name__ == "__main__":
    main()
