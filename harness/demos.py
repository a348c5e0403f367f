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


def return_rows(settings: list[Setting], root: Path, draw: int = 0) -> list[dict[str, Any]]:
    """Each built demonstrator's demonstrations: count, mean and std of their return, the paper's
    Table 4 return of the setting, its feasibility label and its file."""
    from algos.pipeline import demonstration_path

    rows = []
    for s in settings:
        for d in s.demonstrators:
            path = demonstration_path(root, s.name, d.name, draw)
            if not path.exists():
                continue
            rets = np.array([t.ret for t in DemonstrationSet.load(path).trajectories])
            rows.append(
                {
                    "setting": s.name,
                    "demonstrator": d.name,
                    "feasible": d.feasible,
                    "demonstrations": len(rets),
                    "return_mean": float(rets.mean()),
                    "return_std": float(rets.std()),
                    "paper_return": s.paper_demo_return,
                    "draw": draw,
                    "path": str(path),
                }
            )
    return rows


def return_table(settings: list[Setting], root: Path, draw: int = 0) -> str:
    """Markdown: mean return of each demonstrator's demonstrations against the paper's Table 4."""
    lines = [
        "| setting | demonstrator | demonstrations | return (mean +- std) | paper Table 4 | ratio |",
        "|---|---|---|---|---|---|",
    ]
    for r in return_rows(settings, root, draw):
        paper = r["paper_return"]
        ratio = f"{r['return_mean'] / paper:.0%}" if paper else ""
        lines.append(
            f"| {r['setting']} | {r['demonstrator']} | {r['demonstrations']} | "
            f"{r['return_mean']:.1f} +- {r['return_std']:.1f} | {paper if paper else ''} | {ratio} |"
        )
    return "\n".join(lines)


__all__: list[Any] = ["build_many", "return_rows", "return_table"]
