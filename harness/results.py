"""Small committed results files: what a sweep found, readable without the MLflow store.

``results/<experiment>/trials.json`` is written when a sweep ends: per finished trial its config,
final and best return, learning curve and mean weight per demonstrator, with the git commit and
the content hash of every demonstrator's demonstrations the sweep ran on, and the analysis table.
No policies and no demonstrations.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from harness import paths


def results_dir(experiment: str) -> Path:
    return paths.ROOT / "results" / experiment


def write_sweep_results(
    experiment: str,
    description: str,
    finished: Sequence[tuple[Mapping[str, Any], Mapping[str, Any]]],
    table: str,
    provenance: Mapping[str, Any],
) -> Path:
    """``finished``: (trial config, final result) of every finished trial; ``provenance``: the
    sweep's (harness.provenance: commit, demonstrations). Returns the file."""
    trials = []
    for trial, m in finished:
        extra = json.loads(m.get("weights_json", "{}"))
        trials.append(
            {
                "trial": dict(trial),
                "final_return": float(m["eval/final_return"]),
                "best_return": float(m["eval/best_return"]),
                "mean_weights": {k.split("/")[1]: float(v) for k, v in m.items() if k.endswith("/mean_weight")},
                "curve": extra.get("curve"),
            }
        )
    out = results_dir(experiment) / "trials.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    body = {
        "experiment": experiment,
        "description": description,
        "git_commit": provenance.get("git_commit"),
        "demonstrations": {
            name: {d: summary["sha256"] for d, summary in demos.items()}
            for name, demos in provenance.get("demonstrations", {}).items()
        },
        "trials": sorted(trials, key=lambda t: (t["trial"]["method"], t["trial"]["seed"])),
        "table": table,
    }
    tmp = out.with_name(".trials.json.tmp")
    tmp.write_text(json.dumps(body, indent=1))
    tmp.replace(out)
    return out
