"""Where D's rule for demonstrations of unequal length can change D: per setting and method, how
many scored pieces are shorter than D's horizon for a full demonstration.

``fmdp.unequal_lengths`` (``sum``, ``mass``, ``last``) decides what D (and E under
``weights.distance: relative``) does with the steps a scored piece lacks: a demonstration, or with
``fmdp.windows`` W > 1 one of its W windows, that has fewer steps than D's horizon for a full one
(``algos.fmdp.full_horizon``: the f-MDP horizon of the imitator's episode limit). Where no piece
is shorter, the three rules give the same D from the same f-MDP (the f-MDP's training does not
read the option), so the positive-control rule has nothing to choose between: its candidates tie,
and a tie keeps the first (the default, ``sum``). This counts those pieces from the demonstrations
and each method's stage-1 options, without training anything (seconds per setting):

    .venv/bin/python benchmarks/unequal_lengths.py [--settings hopper walker2d-first ...] [--draw 0]
        [--json-out results/unequal-lengths/reach.json]

Settings whose demonstrations are not built are listed as such; where none is, the script stops
with an error (exit 2) and writes nothing.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from algos.demonstrations import DemonstrationSet
from algos.fmdp import full_horizon
from algos.pipeline import demonstration_path
from envs import get_setting
from envs.settings import SETTINGS
from harness import paths
from harness.config import make_trial_config
from harness.provenance import content_digests, write_benchmark_result

METHODS = ("ours", "ours-paper", "ours-tuned")


def reach(setting_name: str, draw: int = 0) -> list[dict[str, Any]]:
    """One row per method of ``setting_name``: D's full horizon, the windows, and per demonstrator
    its demonstrations, the shortest one's transitions, the scored pieces and how many of them are
    shorter than the full horizon (where ``unequal_lengths`` changes D). [] when a demonstrator's
    file is not built."""
    setting = get_setting(setting_name)
    files = {d.name: demonstration_path(paths.data_dir(), setting_name, d.name, draw) for d in setting.demonstrators}
    if not all(f.exists() for f in files.values()):
        return []
    demos = {n: DemonstrationSet.load(f) for n, f in files.items()}
    digests = content_digests(demos)  # once per setting, not once per method
    env = setting.imitator.make()
    rows = []
    try:
        for method in METHODS:
            cfg = make_trial_config({"setting": setting_name, "method": method}).fmdp
            per: dict[str, Any] = {}
            fulls = set()
            for name, ds in demos.items():
                full = full_horizon(env, ds, cfg)
                fulls.add(full)
                lengths = [len(t) for t in ds.trajectories]
                pieces = [cfg.horizon_steps(n) for n in lengths for _ in cfg.window_starts(n)]
                per[name] = {
                    "demonstrations": len(lengths),
                    "shortest": min(lengths),
                    "pieces": len(pieces),
                    "short_pieces": sum(p < full for p in pieces),
                    "full_horizon": full,
                }
            rows.append(
                {
                    "setting": setting_name,
                    "method": method,
                    "draw": draw,
                    "gamma_f": cfg.gamma_f,
                    "horizon": cfg.horizon,
                    "windows": cfg.windows,
                    "full_horizon": sorted(fulls),
                    "demonstrations_sha256": digests,
                    "demonstrators": per,
                    "short_pieces": sum(r["short_pieces"] for r in per.values()),
                }
            )
    finally:
        env.close()
    return rows


def table(rows: list[dict[str, Any]], missing: list[str]) -> str:
    lines = [
        "| setting | method | gamma_f, horizon, windows | D's full horizon (steps) | shortest demonstration per demonstrator | pieces shorter than it / pieces scored |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        shortest = " / ".join(f"{n} {d['shortest']}" for n, d in r["demonstrators"].items())
        pieces = sum(d["pieces"] for d in r["demonstrators"].values())
        full = ", ".join(str(f) for f in r["full_horizon"])
        lines.append(
            f"| {r['setting']} | {r['method']} | {r['gamma_f']}, {r['horizon']}, {r['windows']} | {full} "
            f"| {shortest} | {r['short_pieces']} / {pieces} |"
        )
    lines += [f"| {s} | not built | | | | |" for s in missing]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS), metavar="SETTING")
    ap.add_argument("--draw", type=int, default=0)
    ap.add_argument("--json-out", help="also write the rows to this file")
    args = ap.parse_args()
    rows, missing = [], []
    for name in args.settings:
        got = reach(name, args.draw)
        rows += got
        if not got:
            missing.append(name)
    if not rows:
        flag = f" --draw {args.draw}" if args.draw else ""
        print(
            f"unequal_lengths.py: error: no demonstrations of draw {args.draw} are built for {', '.join(missing)}"
            f" (run `harness demos build {' '.join(missing)}{flag}`)",
            file=sys.stderr,
        )
        sys.exit(2)
    print(table(rows, missing))
    if args.json_out:
        write_benchmark_result(args.json_out, {"draw": args.draw, "not_built": missing, "rows": rows})
        print(f"wrote {args.json_out}")


if __name__ == "__main__":
    main()
