"""The power check's table, backbone by setting, from the committed results files.

The bar a stage-2 backbone must clear before ours is compared on MuJoCo: with the oracle weighting,
at most 1e6 environment steps per trial and 5 seeds (the choosing seeds 0-4), the oracle ends at
70% or more of the imitator's ceiling on at least 3 of Hopper, Swimmer, Walker2d first and
HalfCheetah first, and above gail with Welch p < 0.05 on at least 2 of them. A cell makes one
comparison (the oracle against gail), so Holm's correction leaves its p as it is.

Each row of the plan (``benchmarks/power_check.yaml``) is a backbone at a budget and the results
folders of ``harness sweep --results`` that hold its trials (its ``trials``: the config values
every oracle and gail trial of the row must have, checked); a cell is a setting's oracle and gail
trials of the plan's seeds found in those folders (a row's ``no_results_file`` gives the numbers of
a cell measured before results files were kept: shown, but counted as open, since nothing here
can check them). A cell is complete with every seed of both; a
row passes when its complete cells clear both bars, fails when its complete cells cannot clear them
whatever the missing cells give, and is undecided otherwise. For a cell short of seeds the table
gives what the missing oracle seeds would have to end at, on average, to bring it to 70%, and a
cell where a trial (of either method) ends above the ceiling says so: there the ceiling is not the
best the imitator can reach, and its 70% bar is a weak one.

A setting's ceiling is the best return its imitator is known to reach, by the rule of
``harness report`` (``harness.report.ceilings_for``): what the row's results files recorded,
unless the imitator's committed expert now beats it. The line under the table names the
ceilings used and which came from an expert trained since the sweeps ran.

    .venv/bin/python benchmarks/power_check.py [--plan benchmarks/power_check.yaml] [--json-out FILE]
        [--plot FILE.png]

``--plot`` draws every cell's seeds, the oracle's and gail's, as shares of the ceiling, a panel
per setting and a column per row (a row's ``label`` names its column).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from harness import paths
from harness.analysis import welch_p_value
from harness.errors import UsageError
from harness.provenance import write_benchmark_result
from harness.results import TrialRecord, load_results

SETTINGS = ("hopper", "swimmer", "walker2d-first", "halfcheetah-first")
SHARE_BAR = 0.7
P_BAR = 0.05
SETTINGS_AT_SHARE = 3
SETTINGS_AT_P = 2
MAX_STEPS = 1_000_000
PLAN = paths.CHECKOUT / "benchmarks" / "power_check.yaml"


def load_plan(path: Path) -> dict[str, Any]:
    try:
        plan = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise UsageError(f"cannot read the plan {path} ({exc})") from None
    if not isinstance(plan, dict) or not isinstance(plan.get("rows"), list) or not plan["rows"]:
        raise UsageError(f"{path}: the plan needs a list of rows")
    for i, row in enumerate(plan["rows"]):
        if not isinstance(row, dict) or not isinstance(row.get("backbone"), str) or not row.get("folders"):
            raise UsageError(f"{path}: row {i + 1} needs a backbone (text) and its results folders")
        if not isinstance(row.get("label", ""), str):
            raise UsageError(f"{path}: row {i + 1}'s label must be text")
    return plan


def trial_steps(r: TrialRecord) -> int:
    """The environment steps a trial ran: its last evaluation's step, or its config's GAIfO steps
    where that is more (a generator that collects whole rollouts, PPO's, can run past its budget)."""
    budget = int(float(r.params.get("gaifo.steps") or 0))
    return max(budget, int(r.curve[-1][0]) if r.curve else 0)


def check_row_trials(row: dict[str, Any], records: list[TrialRecord], seeds: list[int]) -> None:
    """Every oracle and gail trial of the row's seeds has the row's ``trials`` values (flattened
    config fields, e.g. ``gaifo.generator: sac``); a field that a results file does not record
    (written before the field existed) is not checked. UsageError naming the first that differs."""
    for r in records:
        if r.method not in ("oracle", "gail") or r.seed not in seeds:
            continue
        for field, want in (row.get("trials") or {}).items():
            got = r.params.get(field)
            if got is None:
                continue
            try:
                same = float(got) == float(want)
            except (TypeError, ValueError):
                same = str(got) == str(want)
            if not same:
                raise UsageError(
                    f"row {row['backbone']!r}: {r.setting} {r.method} seed {r.seed} ran {field} {got}, not {want}"
                )


def cell(records: list[TrialRecord], setting: str, seeds: list[int], ceiling: float | None) -> dict[str, Any]:
    found = {
        m: {r.seed: r for r in records if r.setting == setting and r.method == m and r.seed in seeds}
        for m in ("oracle", "gail")
    }
    finals = {m: {str(s): found[m][s].final_return for s in seeds if s in found[m]} for m in found}
    oracle, gail = list(finals["oracle"].values()), list(finals["gail"].values())
    out: dict[str, Any] = {
        **finals,
        "steps": sorted({trial_steps(r) for by_seed in found.values() for r in by_seed.values()}),
        "ceiling": ceiling,
        "complete": len(oracle) == len(seeds) and len(gail) == len(seeds),
    }
    if not oracle and not gail:
        out["status"] = "not run"
        return out
    if ceiling is None:
        raise UsageError(f"the results files of {setting}'s trials record no ceiling for it")
    out["oracle_share"] = float(np.mean(oracle)) / ceiling if oracle else None
    # a trial of the imitator that ends above the ceiling: the ceiling is not the best it can reach
    out["best_final_share"] = max(oracle + gail) / ceiling
    out["gail_share"] = float(np.mean(gail)) / ceiling if gail else None
    p = welch_p_value(oracle, gail) if len(oracle) > 1 and len(gail) > 1 else float("nan")
    out["p"] = None if np.isnan(p) else float(p)
    out["oracle_above"] = bool(oracle and gail and np.mean(oracle) > np.mean(gail))
    out["meets_share"] = out["oracle_share"] is not None and out["oracle_share"] >= SHARE_BAR
    out["meets_p"] = out["oracle_above"] and out["p"] is not None and out["p"] < P_BAR
    missing = len(seeds) - len(oracle)
    if missing and oracle:
        out["missing_oracle_need_share"] = (SHARE_BAR * ceiling * len(seeds) - sum(oracle)) / missing / ceiling
    out["status"] = "complete" if out["complete"] else "partial"
    return out


def verdict(cells: dict[str, dict[str, Any]]) -> str:
    done = [c for c in cells.values() if c["complete"]]
    open_ = len(cells) - len(done)
    share = sum(c["meets_share"] for c in done)
    p = sum(c["meets_p"] for c in done)
    if any(max(c["steps"], default=0) > MAX_STEPS for c in cells.values()):
        return "not the check: a trial ran more than 1e6 steps"
    if share >= SETTINGS_AT_SHARE and p >= SETTINGS_AT_P:
        return f"passes: 70% on {share}, p < 0.05 on {p}"
    if share + open_ < SETTINGS_AT_SHARE or p + open_ < SETTINGS_AT_P:
        return f"fails: 70% on {share}, p < 0.05 on {p} of {len(done)} complete, {open_} open"
    return f"undecided: 70% on {share}, p < 0.05 on {p} of {len(done)} complete, {open_} open"


def analyse(plan: dict[str, Any], root: Path) -> dict[str, Any]:
    seeds = [int(s) for s in plan.get("seeds", [0, 1, 2, 3, 4])]
    rows = []
    for row in plan["rows"]:
        records: list[TrialRecord] = []
        ceilings: dict[str, float] = {}
        for folder in row["folders"]:
            header, found = load_results(root / folder)
            records += found
            for setting, value in header["ceilings"].items():
                if ceilings.setdefault(setting, value) != value:  # the row's folders must agree on it
                    raise UsageError(
                        f"row {row['backbone']!r}: {folder} records {setting}'s ceiling as {value}, "
                        f"another of its folders as {ceilings[setting]}"
                    )
        seen: set[tuple[str, str, int]] = set()
        for r in records:
            key = (r.setting, r.method, r.seed)
            if key in seen and r.method in ("oracle", "gail") and r.seed in seeds:
                raise UsageError(
                    f"row {row['backbone']!r}: {r.setting} {r.method} seed {r.seed} is in two results files"
                )
            seen.add(key)
        check_row_trials(row, records, seeds)
        for setting in sorted({r.setting for r in records}):
            builds = sorted(
                {(r.params.get("demo_draw", "0"), r.demonstrations) for r in records if r.setting == setting}
            )
            if len(builds) > 1:
                named = ", ".join(f"draw {d} build {b or 'unrecorded'}" for d, b in builds)
                raise UsageError(f"row {row['backbone']!r}: {setting}'s trials ran on other demonstrations ({named})")
        from harness.report import ceilings_for  # here: importing the report costs seconds

        best, _ = ceilings_for(list(SETTINGS), [ceilings])
        cells = {s: cell(records, s, seeds, best.get(s)) for s in SETTINGS}
        for s, c in cells.items():
            c["recorded_ceiling"] = ceilings.get(s)
        for s, text in (row.get("no_results_file") or {}).items():
            if s not in cells or cells[s]["status"] != "not run":
                raise UsageError(f"row {row['backbone']!r}: no_results_file names {s}, which is not an empty cell")
            cells[s]["elsewhere"] = str(text)
        rows.append(
            {
                "backbone": row["backbone"],
                "label": row.get("label") or row["backbone"],
                "folders": list(row["folders"]),
                "cells": cells,
                "verdict": verdict(cells),
            }
        )
    return {
        "seeds": seeds,
        "rule": {
            "share": SHARE_BAR,
            "p": P_BAR,
            "settings_at_share": SETTINGS_AT_SHARE,
            "settings_at_p": SETTINGS_AT_P,
            "max_steps": MAX_STEPS,
        },
        "rows": rows,
    }


def _steps(steps: list[int]) -> str:
    return "/".join(f"{s:.0e}".replace("e+0", "e") if float(f"{s:.0e}") == s else f"{s:,}" for s in steps)


def cell_text(c: dict[str, Any], n_seeds: int) -> str:
    if c["status"] == "not run":
        return f"no results file; {c['elsewhere']}" if c.get("elsewhere") else "not run"
    share = "n/a" if c["oracle_share"] is None else f"{100 * c['oracle_share']:.0f}%"
    p = "n/a" if c["p"] is None else f"{c['p']:.2g}"
    bold = c["complete"] and c["meets_share"] and c["meets_p"]
    behind = c["oracle"] and c["gail"] and not c["oracle_above"]
    text = f"{share}, p = {p}" + (" (gail ahead)" if behind else "") + f" at {_steps(c['steps'])}"
    if bold:
        text = f"**{text}**"
    if c.get("best_final_share", 0.0) > 1.0:
        text += f" (a trial ends at {100 * c['best_final_share']:.0f}% of the ceiling)"
    if not c["complete"]:
        text += f" ({len(c['oracle'])} oracle, {len(c['gail'])} gail of {n_seeds} seeds"
        need = c.get("missing_oracle_need_share")
        text += f"; the rest need {100 * need:.0f}% for 70%)" if need is not None else ")"
    return text


NAMES = {
    "hopper": "Hopper",
    "swimmer": "Swimmer",
    "walker2d-first": "Walker2d first",
    "halfcheetah-first": "HalfCheetah first",
}


def ceiling_line(body: dict[str, Any]) -> str:
    """The ceilings the cells used, per setting, and which came from an imitator's expert trained
    since the results files recorded a lower one."""
    parts = []
    for s in SETTINGS:
        cells = [r["cells"][s] for r in body["rows"] if r["cells"][s]["status"] != "not run"]
        if not cells:
            continue
        shown = list(dict.fromkeys(f"{c:.4g}" for c in sorted({c["ceiling"] for c in cells})))
        recorded = sorted(c["recorded_ceiling"] for c in cells if c["recorded_ceiling"] is not None)
        lower = [x for x in dict.fromkeys(f"{r:.4g}" for r in recorded) if x not in shown]
        text = f"{NAMES[s]} {' / '.join(shown)}"
        if lower:
            text += f" (the imitator's expert now; the results files recorded {' / '.join(lower)})"
        parts.append(text)
    return (
        "Ceilings, the best return each imitator is known to reach (what the results files recorded, "
        "unless the imitator's committed expert now beats it): " + ", ".join(parts) + "."
    )


def table(body: dict[str, Any]) -> str:
    lines = [
        "| backbone | " + " | ".join(NAMES[s] for s in SETTINGS) + " | the check |",
        "|---" * (len(SETTINGS) + 2) + "|",
    ]
    for row in body["rows"]:
        cells = [cell_text(row["cells"][s], len(body["seeds"])) for s in SETTINGS]
        lines.append(f"| {row['backbone']} | " + " | ".join(cells) + f" | {row['verdict']} |")
    return "\n".join(lines) + "\n\n" + ceiling_line(body)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--plan", type=Path, default=PLAN, help="the rows and their results folders")
    p.add_argument("--json-out", type=Path, help="also write every cell's numbers to this file")
    p.add_argument("--plot", type=Path, help="also draw every cell's seeds into this PNG")
    args = p.parse_args()
    try:
        body = analyse(load_plan(args.plan), paths.CHECKOUT)
    except UsageError as exc:
        print(f"power_check.py: error: {exc}", file=sys.stderr)
        sys.exit(2)
    body["table"] = table(body)
    print(body["table"])
    if args.json_out:
        write_benchmark_result(args.json_out, body)
    if args.plot:
        from harness.plots import close, power_check_figure

        args.plot.parent.mkdir(parents=True, exist_ok=True)
        fig = power_check_figure(body, NAMES)
        fig.savefig(args.plot, dpi=110)
        close(fig)


if __name__ == "__main__":
    main()
