"""Building demonstrations for several settings at once: one Ray task per demonstrator."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import ray

from algos.demonstrations import DemonstrationSet
from algos.pipeline import build_demonstrator
from envs import Setting, get_setting


@ray.remote(num_cpus=1)
def _build(setting: str, demonstrator: str, root: str, experts_root: str, count: int | None, draw: int) -> str:
    import torch

    torch.set_num_threads(1)
    s = get_setting(setting)
    return str(build_demonstrator(s, demonstrator, Path(root), Path(experts_root), count, draw=draw))


def build_many(
    settings: list[Setting],
    root: Path,
    experts_root: Path,
    count: int | None,
    on_done: Callable[[str, str, Path], None] | None = None,
    draw: int = 0,
) -> dict[tuple[str, str], Path]:
    """Every demonstrator of every setting, in parallel on the Ray cluster (at most ``count`` each;
    draw ``draw``: ``algos.pipeline.build_demonstrator``)."""
    jobs = {}
    for s in settings:
        for d in s.demonstrators:
            n = None if count is None else min(count, d.count)
            jobs[_build.remote(s.name, d.name, str(root), str(experts_root), n, draw)] = (s.name, d.name)
    out = {}
    pending = list(jobs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        key = jobs[done[0]]
        out[key] = Path(ray.get(done[0]))
        if on_done:
            on_done(*key, out[key])
    return out


def return_rows(
    settings: list[Setting], root: Path, draw: int = 0, experts_root: Path | None = None
) -> list[dict[str, Any]]:
    """Each demonstrator's demonstrations: count, how many end before the setting's horizon (a
    fall, or a goal reached), mean and std of their return, that mean as a share of the
    imitator's ceiling (``algos.experts.imitator_ceiling``: its planner, or its committed expert
    under ``experts_root``; none without either), the paper's Table 4 return of the setting, the
    feasibility label, the file (``path``, and ``file`` relative to ``root``) and its content
    hash (``harness.provenance.dataset_summary``, as runs record it). A demonstrator whose file
    is not built gets a row with ``built`` False and nothing else measured."""
    from algos.experts import imitator_ceiling
    from algos.pipeline import demonstration_path
    from harness.provenance import dataset_summary

    rows = []
    for s in settings:
        files = {d.name: demonstration_path(root, s.name, d.name, draw) for d in s.demonstrators}
        # the planner's ceiling costs episodes: only for a setting with something to compare with it
        ceiling = imitator_ceiling(s, experts_root) if any(p.exists() for p in files.values()) else None
        for d in s.demonstrators:
            path = files[d.name]
            row: dict[str, Any] = {
                "setting": s.name,
                "demonstrator": d.name,
                "feasible": d.feasible,
                "draw": draw,
                "path": str(path),
                "file": str(path.relative_to(root)),
                "built": path.exists(),
            }
            if path.exists():
                demos = DemonstrationSet.load(path)
                summary = dataset_summary(demos)
                row.update(
                    demonstrations=summary["trajectories"],
                    shorter_than_horizon=sum(len(t) < s.horizon for t in demos.trajectories),
                    return_mean=summary["mean_return"],
                    return_std=float(np.std([t.ret for t in demos.trajectories])),
                    ceiling=ceiling,
                    share_of_ceiling=summary["mean_return"] / ceiling if ceiling else None,
                    paper_return=s.paper_demo_return,
                    sha256=summary["sha256"],
                )
            rows.append(row)
    return rows


def return_table(rows: list[dict[str, Any]]) -> str:
    """Markdown of ``return_rows``: each demonstrator's demonstrations, their return against the
    imitator's ceiling and the paper's Table 4."""
    lines = [
        "| setting | demonstrator | label | demonstrations (shorter than the horizon) | return (mean +- std) "
        "| share of the imitator's ceiling | paper Table 4 | share of Table 4 | sha256 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        label = "feasible" if r["feasible"] else "infeasible"
        if not r["built"]:
            lines.append(f"| {r['setting']} | {r['demonstrator']} | {label} | not built | | | | | |")
            continue
        paper = r["paper_return"]
        of_paper = f"{r['return_mean'] / paper:.0%}" if paper else ""
        share = "" if r["share_of_ceiling"] is None else f"{r['share_of_ceiling']:.0%} of {r['ceiling']:.4g}"
        lines.append(
            f"| {r['setting']} | {r['demonstrator']} | {label} | {r['demonstrations']} "
            f"({r['shorter_than_horizon']}) | {r['return_mean']:.1f} +- {r['return_std']:.1f} | {share} "
            f"| {paper if paper else ''} | {of_paper} "
            f"| {r['sha256'][:12]} |"
        )
    return "\n".join(lines)


__all__: list[Any] = ["build_many", "return_rows", "return_table"]
