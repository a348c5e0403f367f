"""A local sweep's wall time and CPU under different trial resources, side by side in one run.

Runs the same sweep (the demo's embedded spec by default, or SPEC with --profile) once per variant
of its ``resources`` in each repeat, the variants' order turning between repeats, each as
``harness sweep --json -q`` in a fresh home (its own MLflow store, Tune storage and empty f-MDP
cache) on its own local 2-CPU Ray, the demonstrations shared and built before the first run. For
each run it prints the wall time and the CPU seconds of the sweep's process tree (its driver,
Ray's daemons, the trial and f-MDP actor processes: benchmarks/suite_cpu.py reads /proc twice a
second, other processes on the machine are left out), and how many processes that tree started.
Then whether every variant gave every trial the same final return and the same mean weights (a
trial seeds its f-MDPs by demonstrator, whichever actor trains them, so resources must not change
what a sweep finds), and each variant's totals over the repeats against the first's. Usage:

    .venv/bin/python benchmarks/sweep_resources.py [--spec SPEC --profile P] [--base JSON]
        [--variant NAME=JSON ...] [--repeats R] [--json-out FILE]

``--base`` is merged over the spec's base section by section (tiny budgets, say); each
``--variant`` is a name and a ``resources`` mapping (default: the local default of four actors of
0.125 CPU per trial, and one actor of 0.5 CPU training the trial's f-MDPs one after another).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml
from suite_cpu import descends, sample

from algos.config import deep_merge
from harness import paths
from harness.config import sweep_spec_from_dict
from harness.errors import UsageError, describe_validation_error
from harness.provenance import write_benchmark_result

DEFAULT_VARIANTS = {
    "4 actors of 0.125 CPU": {"trial_cpus": 0.5, "actor_cpus": 0.125, "max_actors": 4},
    "1 actor of 0.5 CPU": {"trial_cpus": 0.5, "actor_cpus": 0.5, "max_actors": 1},
}


def spec_dict(spec_path: str | None, profile: str | None, base: dict[str, Any]) -> dict[str, Any]:
    """The sweep to time, as a plain spec (its profile applied), ``base`` merged over its base."""
    from harness.cli import DEMO_SPEC
    from harness.config import load_sweep_spec

    spec = load_sweep_spec(spec_path) if spec_path else sweep_spec_from_dict(DEMO_SPEC)
    if profile:
        spec = spec.with_profile(profile)
    raw = spec.model_dump(mode="json", exclude={"profiles", "resources"}, exclude_none=True)
    raw["base"] = deep_merge(raw["base"], base)
    return raw


def run_once(spec: dict[str, Any], resources: dict[str, Any], data: Path) -> dict[str, Any]:
    """One sweep in a fresh home: wall time, its process tree's CPU, and each trial's outcome."""
    with tempfile.TemporaryDirectory(prefix="sweep-resources-") as tmp:
        home = Path(tmp)
        spec_file = home / "spec.yaml"
        spec_file.write_text(yaml.safe_dump({**spec, "resources": resources}))
        env = {**os.environ, "HARNESS_HOME": str(home), "HARNESS_DATA": str(data)}
        for name in ("MLFLOW_TRACKING_URI", "HARNESS_TUNE_STORAGE", "HARNESS_FMDP_CACHE"):
            env.pop(name, None)
        command = [sys.executable, "-m", "harness.cli", "sweep", str(spec_file), "--json", "-q"]
        seen: dict[tuple[str, str], tuple[str, float]] = {}
        parents: dict[str, str] = {}
        sample(seen, parents)
        before = set(seen)
        start = time.monotonic()
        proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        root = str(proc.pid)
        while proc.poll() is None:
            sample(seen, parents)
            time.sleep(0.5)
        wall = time.monotonic() - start
        out, err = proc.communicate()
        if proc.returncode != 0:
            raise RuntimeError(f"the sweep exited {proc.returncode}: {err.strip()[-2000:]}")
        tree = [(key, cpu) for key, (_, cpu) in seen.items() if key not in before and descends(key[0], root, parents)]
        trials = json.loads(out)["trials"]
    return {
        "wall_s": round(wall, 1),
        "cpu_s": round(sum(cpu for _, cpu in tree), 1),
        "processes": len(tree),
        "trials": {
            f"{t['setting']} {t['method']} seed {t['seed']}": {
                "final_return": t["final_return"],
                "mean_weights": t.get("mean_weights"),
            }
            for t in trials
        },
    }


def parse_variant(text: str) -> tuple[str, dict[str, Any]]:
    name, sep, body = text.partition("=")
    if not sep or not name:
        raise UsageError(f"--variant {text!r}: expected NAME=JSON")
    try:
        resources = json.loads(body)
    except json.JSONDecodeError:
        raise UsageError(f"--variant {name!r}: its resources are not JSON") from None
    from pydantic import ValidationError

    from harness.config import Resources

    try:
        Resources.model_validate(resources)
    except ValidationError as exc:
        raise UsageError(f"--variant {name!r}: {describe_validation_error(exc, 'resources.')}") from None
    return name, resources


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", help="a sweep spec (default: the demo's embedded spec)")
    ap.add_argument("--profile", help="the spec's profile to run")
    ap.add_argument("--base", default="{}", help="JSON merged over the spec's base (e.g. tiny budgets)")
    ap.add_argument("--variant", action="append", default=[], help="NAME=JSON resources (repeatable)")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--json-out", help="write the runs here (with the command and commit)")
    args = ap.parse_args()
    try:
        if args.repeats < 1:
            raise UsageError(f"--repeats {args.repeats}: give at least 1")
        try:
            base = json.loads(args.base)
        except json.JSONDecodeError:
            raise UsageError("--base is not JSON") from None
        if not isinstance(base, dict):
            raise UsageError("--base must be a JSON object")
        variants = dict(parse_variant(v) for v in args.variant) if args.variant else DEFAULT_VARIANTS
        if len(variants) < 2:
            raise UsageError("give at least two variants to compare")
        spec = spec_dict(args.spec, args.profile, base)
        sweep_spec_from_dict(spec)  # validated before anything runs
    except UsageError as exc:
        print(f"sweep_resources: error: {exc}", file=sys.stderr)
        return 2

    from algos.pipeline import load_demonstrations
    from envs import get_setting

    data = paths.data_dir()
    settings = set(spec["grid"].get("setting", [])) | {spec["base"].get("setting", "pointmass")}
    for name in sorted(settings):
        load_demonstrations(get_setting(name), data)  # the point mass builds its own here, once

    names = list(variants)
    runs = []
    for r in range(args.repeats):
        order = names if r % 2 == 0 else names[::-1]
        for name in order:
            run = {"variant": name, "repeat": r, "resources": variants[name], **run_once(spec, variants[name], data)}
            runs.append(run)
            print(
                f"repeat {r} {name}: {run['wall_s']:.1f} s wall, {run['cpu_s']:.1f} CPU s, "
                f"{run['processes']} processes",
                flush=True,
            )
    reference = runs[0]["trials"]
    same = all(run["trials"] == reference for run in runs)
    print(f"\nevery run gave every trial the same final return and mean weights: {'yes' if same else 'NO'}")
    totals = {n: [sum(run[k] for run in runs if run["variant"] == n) for k in ("wall_s", "cpu_s")] for n in names}
    first = totals[names[0]]
    print(f"{'variant':<28} {'wall s':>8} {'/ first':>8} {'CPU s':>8} {'/ first':>8}")
    for n in names:
        wall, cpu = totals[n]
        print(f"{n:<28} {wall:8.1f} {wall / first[0]:8.2f} {cpu:8.1f} {cpu / first[1]:8.2f}")
    if args.json_out:
        write_benchmark_result(
            args.json_out,
            {
                "spec": spec,
                "variants": variants,
                "runs": runs,
                "identical_outcomes": same,
                "totals": {n: {"wall_s": round(t[0], 1), "cpu_s": round(t[1], 1)} for n, t in totals.items()},
            },
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
