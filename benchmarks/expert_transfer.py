"""How each demonstrator's own expert does in the imitator's dynamics: a check on the labels.

The settings label demonstrators i and ii feasible (dynamics nearest the imitator's) and iii, iv
infeasible. Whether a demonstration is feasible is a property of the behaviour, not of the
dynamics' parameter: a slow gait that never needs the traction of a high-friction floor may be
reproducible on a low-friction one. This script runs every demonstrator's committed expert
(deterministic, ``--episodes`` episodes) in its own dynamics and in the imitator's, and prints the
two mean returns and their ratio. A ratio near 1 says the expert's behaviour transfers as is (the
demonstrations are feasible for the imitator, whatever the label); a low one says this policy does
not transfer unchanged (a lower bound only: an adapted policy might do better). Usage:

    .venv/bin/python benchmarks/expert_transfer.py [--settings walker2d-first ...] [--episodes 10] \
        [--out results/expert-transfer]

Needs the committed experts only (no demonstrations). ``--out`` also writes the table
(``table.md``) and each row with the experts' content digests (``transfer.json``) there.
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algos.demonstrations import episode_returns
from algos.experts import ExpertPolicy
from envs import MUJOCO_SETTINGS, get_setting
from harness.expert_training import experts_dir
from harness.provenance import write_benchmark_result

SEED = 500_000
"""Reset seeds of the episodes (not those of the built demonstrations)."""


def transfer(setting_name: str, episodes: int) -> list[dict[str, Any]]:
    setting = get_setting(setting_name)
    rows = []
    for d in setting.demonstrators:
        expert = ExpertPolicy(experts_dir() / d.variant.name)
        returns = {}
        for where, variant in (("own", d.variant), ("imitator", setting.imitator)):
            env = variant.make()
            returns[where] = float(np.mean(episode_returns(env, expert, episodes, SEED)))
            env.close()
        digest = hashlib.sha256()
        for f in sorted((experts_dir() / d.variant.name).iterdir()):
            digest.update(f.name.encode() + f.read_bytes())
        rows.append(
            {
                "setting": setting_name,
                "demonstrator": d.name,
                "feasible": d.feasible,
                "expert_digest": digest.hexdigest()[:16],
                **returns,
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--settings",
        nargs="+",
        default=[s.name for s in MUJOCO_SETTINGS],
        choices=[s.name for s in MUJOCO_SETTINGS],
        metavar="SETTING",
    )
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--out", type=Path, help="also write table.md and transfer.json into this folder")
    args = ap.parse_args()
    torch.set_num_threads(1)
    lines = [
        "| setting | demonstrator | return in its own dynamics | in the imitator's | ratio |",
        "|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    rows = []
    for name in args.settings:
        for r in transfer(name, args.episodes):
            star = "*" if r["feasible"] else ""
            r["ratio"] = r["imitator"] / r["own"] if abs(r["own"]) > 1e-9 else None
            ratio = "nan" if r["ratio"] is None else f"{r['ratio']:.2f}"
            lines.append(
                f"| {r['setting']} | {r['demonstrator']}{star} | {r['own']:.1f} | {r['imitator']:.1f} | {ratio} |"
            )
            print(lines[-1], flush=True)
            rows.append(r)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "table.md").write_text("\n".join(lines) + "\n")
        record = {"episodes": args.episodes, "reset_seed": SEED, "rows": rows}
        write_benchmark_result(args.out / "transfer.json", record)


if __name__ == "__main__":
    main()
