"""What DCC's translation adds to the policy it translates, from a results file of DCC trials.

A DCC trial's curve starts at step 0 with the demonstrations' cloned policy untranslated (the
identity map), then one evaluation per epoch of its action maps. Per seed: that untranslated
return, the final return (the last epoch), the best translated epoch (the best point after step
0) and final minus untranslated; then mean +- std over seeds of each. Reads only the file.
Usage:

    .venv/bin/python benchmarks/dcc_translation.py results/table3-swimmer-dcc-rebuilt [FOLDER ...]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from harness.errors import UsageError
from harness.results import TrialRecord, load_results


def rows(records: list[TrialRecord]) -> list[dict[str, float]]:
    """Per DCC trial, by seed: untranslated, final, best translated, final minus untranslated."""
    out = []
    for r in sorted((r for r in records if r.params.get("imitation") == "dcc"), key=lambda r: r.seed):
        if len(r.curve) < 2 or r.curve[0][0] != 0:
            raise UsageError(f"the dcc trial of seed {r.seed} has no curve from step 0 to translate")
        untranslated, final = r.curve[0][1], r.final_return
        best = max(v for _, v in r.curve[1:])
        out.append(
            {
                "seed": r.seed,
                "untranslated": untranslated,
                "final": final,
                "best_translated": best,
                "final_minus_untranslated": final - untranslated,
            }
        )
    return out


def table(found: list[dict[str, float]]) -> str:
    lines = ["| | per seed | mean +- std |", "|---|---|---|"]
    for key, label in (
        ("untranslated", "the cloned policy untranslated (step 0)"),
        ("final", "DCC, final"),
        ("best_translated", "DCC, best translated epoch"),
        ("final_minus_untranslated", "final minus untranslated"),
    ):
        x = np.array([r[key] for r in found])
        spread = f"{x.std(ddof=1):.1f}" if len(x) > 1 else "-"
        lines.append(f"| {label} | {' / '.join(f'{v:.1f}' for v in x)} | {x.mean():.1f} +- {spread} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folders", nargs="+", help="results folders (or their trials.json)")
    args = ap.parse_args()
    try:
        found = rows([r for f in args.folders for r in load_results(f)[1]])
        if not found:
            raise UsageError(f"no dcc trial in {', '.join(args.folders)}")
    except UsageError as e:
        print(f"dcc_translation: error: {e}", file=sys.stderr)
        sys.exit(2)
    print(table(found))


if __name__ == "__main__":
    main()
