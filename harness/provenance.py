"""What a result was made from: the checkout's commit and the demonstrations' content.

A sweep computes it once (``run_sweep``) and every place that records a result uses it: each
MLflow trial run and the analysis run get it as tags and the demonstrations as dataset inputs
(harness.tracking), and a results file carries it (harness.results); a benchmark script's
results file carries the commit and its own command line (``write_benchmark_result``).
"""

from __future__ import annotations

import datetime
import functools
import hashlib
import json
import os
import shlex
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from algos.demonstrations import DemonstrationSet
from harness import paths


def git_commit() -> str | None:
    """The checkout's commit (with ``+dirty`` when it has uncommitted changes), or None."""
    try:
        root = paths.CHECKOUT
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "-uno"], cwd=root, capture_output=True, text=True)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return None


@functools.cache
def process_commit() -> str | None:
    """The commit of the code this process runs: ``git_commit`` at its first call here, kept. A
    process keeps the modules it imported, whatever is committed while it runs (a trial's
    process, reused for the next trials, included), so a trial records this, not the checkout's
    commit when it ends."""
    return git_commit()


process_commit()  # at import: the commit of the code this process loads, not of a later checkout


def dataset_summary(demos: DemonstrationSet) -> dict[str, Any]:
    """One demonstrator's demonstrations: content hash (sha256), count, transitions, mean return."""
    return {
        "sha256": demos.content_hash(),
        "trajectories": len(demos),
        "transitions": int(sum(len(tr) for tr in demos.trajectories)),
        "obs_dim": int(demos.obs_dim),
        "mean_return": float(sum(tr.ret for tr in demos.trajectories) / len(demos)),
    }


def content_digests(demos: Mapping[str, DemonstrationSet]) -> dict[str, str]:
    """Each demonstrator's content hash (the sha256 that ``harness demos list`` and results files
    show): what a benchmark row records of the demonstrations it used."""
    return {name: ds.content_hash() for name, ds in demos.items()}


def build_id(digests: Mapping[str, str]) -> str:
    """A short name of one build of a setting's demonstrations: the first 12 hex digits of
    ``demonstrations_digest`` over these content hashes (the prefix of the MLflow tag
    ``demonstrations_sha256`` of trials that used the same set)."""
    return demonstrations_digest({d: {"sha256": h} for d, h in digests.items()})[:12]


def demonstrations_key(setting: str, draw: int = 0) -> str:
    """How provenance names one setting's demonstrations: the setting, with ``.draw<K>`` for K > 0."""
    return setting if draw == 0 else f"{setting}.draw{draw}"


def demonstrations_digest(summaries: Mapping[str, Mapping[str, Any]]) -> str:
    """sha256 over every demonstrator's content hash of one setting (one tag for the whole set)."""
    body = json.dumps({d: s["sha256"] for d, s in sorted(summaries.items())}, sort_keys=True)
    return hashlib.sha256(body.encode()).hexdigest()


def provenance_tags(provenance: Mapping[str, Any], setting: str | None = None) -> dict[str, str]:
    """MLflow tags: the commit, the spec's description and the demonstrations' digest (of
    ``setting``, or one tag per setting)."""
    tags = {"git_commit": provenance.get("git_commit") or "unknown", "description": provenance.get("description", "")}
    demos = provenance.get("demonstrations", {})
    for name in [setting] if setting is not None else sorted(demos):
        if name in demos:
            key = "demonstrations_sha256" if setting is not None else f"demonstrations_sha256/{name}"
            tags[key] = demonstrations_digest(demos[name])
    return tags


def benchmark_command(argv: Sequence[str] | None = None) -> str:
    """The command line that ran a benchmark script, its path relative to the checkout (as
    BENCHMARKS.md gives it), so that a results file says how to remake itself; an argument that
    is an absolute path inside the checkout (``-- /.../.venv/bin/python``) is written relative to
    it too, so that the file names no folder of the machine it ran on."""
    argv = list(sys.argv if argv is None else argv)
    script = Path(argv[0]).resolve()
    if script.is_relative_to(paths.CHECKOUT):
        argv[0] = str(script.relative_to(paths.CHECKOUT))
    for i, arg in enumerate(argv[1:], 1):
        path = Path(os.path.normpath(arg))  # not resolved: a venv's python links out of the checkout
        if path.is_absolute() and path.is_relative_to(paths.CHECKOUT):
            argv[i] = str(path.relative_to(paths.CHECKOUT))
    return shlex.join(argv)


def write_benchmark_result(path: str | Path, body: Mapping[str, Any] | Sequence[Any]) -> Path:
    """Write a benchmark's results file: ``body`` (a mapping, or its rows) with the command that
    made it, the commit of the code the process loaded (``process_commit``: a commit made while a
    long benchmark runs is not the code that ran) and the UTC time as it is written, creating the
    folder."""
    record: dict[str, Any] = {
        "command": benchmark_command(),
        "git_commit": process_commit(),
        "written_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
    record.update(body if isinstance(body, Mapping) else {"rows": list(body)})
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1) + "\n")
    return out
