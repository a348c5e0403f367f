"""How far an off-policy trial's stored episode endings are from the absorbing state.

With ``absorbing`` and ``normalize`` on (the ``sac`` backbone), a terminated episode's last stored
transition must be (absorbing, absorbing), the ending the expert pairs get. SB3 stores an
episode's last next state as VecNormalize's normalised copy (clipped to 10 standard deviations,
in float32), unnormalised again; the absorbing state (zeros, indicator 1) lies far outside the
running statistics, so that round trip moves it. ``DiscriminatorReplayBuffer.add`` now stores it
exactly; this script measures, on the final checkpoints of trials run before that, how far the
stored ending was: in raw terms, and standardised by the trial's final statistics (what its
discriminator and SAC see, where both sides may clip to the same value). Reads the finished
trials' last checkpoints a sweep keeps (``TUNE_DIR/harness-done/*.checkpoint``) and names each
by its method and seed from the sweep's results file (matched on the final return). Usage:

    .venv/bin/python benchmarks/absorbing_ending.py --tune-dir mlruns/tune/EXPERIMENT
        --results results/EXPERIMENT/trials.json [--json-out FILE]
"""

from __future__ import annotations

import argparse
import inspect
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecNormalize

from algos.gaifo import CHECKPOINT_REPLAY, AbsorbingState
from harness.provenance import write_benchmark_result

_DEFAULTS = inspect.signature(VecNormalize.__init__).parameters
CLIP, EPSILON = _DEFAULTS["clip_obs"].default, _DEFAULTS["epsilon"].default  # the trainer keeps both


def measure(checkpoint: Path) -> dict[str, Any]:
    """The stored (absorbing, absorbing) transitions of one checkpoint and their next states'
    distance from the absorbing state, raw and standardised by its final statistics."""
    state = torch.load(checkpoint / "discriminator.pt", weights_only=True)
    rms = state["obs_rms"]
    with np.load(checkpoint / CHECKPOINT_REPLAY) as f:
        obs, nxt = f["observations"], f["next_observations"]
    absorbing = AbsorbingState.absorbing(obs.shape[-1] - 1)
    ends = obs[..., -1] == 1
    row: dict[str, Any] = {"transitions": int(obs.shape[0] * obs.shape[1]), "absorbing_endings": int(ends.sum())}
    if not ends.any():
        return row
    raw = np.abs(nxt[ends] - absorbing).max(axis=1)
    row |= {"raw_max": float(raw.max()), "raw_share_over_0.05": float((raw > 0.05).mean())}
    if rms is not None:
        mean, std = rms["mean"].numpy(), np.sqrt(rms["var"].numpy() + EPSILON)

        def standardise(x: np.ndarray) -> np.ndarray:
            return np.clip((x - mean) / std, -CLIP, CLIP)

        seen = np.abs(standardise(nxt[ends]) - standardise(absorbing)).max(axis=1)
        row |= {"standardised_max": float(seen.max()), "standardised_share_over_1": float((seen > 1).mean())}
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tune-dir", required=True, type=Path)
    parser.add_argument("--results", required=True, type=Path, help="the sweep's results file (trials.json)")
    parser.add_argument("--json-out")
    args = parser.parse_args(argv)
    done = args.tune_dir / "harness-done"
    if not done.is_dir() or not args.results.is_file():
        parser.exit(2, f"absorbing_ending: no {done} or no {args.results}\n")
    trials = json.loads(args.results.read_text())["trials"]
    rows = []
    for checkpoint in sorted(done.glob("*.checkpoint")):
        final = json.loads(checkpoint.with_suffix(".json").read_text())["eval/final_return"]
        match = [t["trial"] for t in trials if abs(t["final_return"] - final) < 1e-9]
        name = {"method": match[0]["method"], "seed": match[0]["seed"]} if len(match) == 1 else {}
        rows.append({**name, "final_return": final, **measure(checkpoint)})
    rows.sort(key=lambda r: (r.get("method", ""), r.get("seed", -1)))
    print(
        "| method | seed | final return | absorbing endings | raw: max distance, share > 0.05 | standardised: max, share > 1 |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        raw = f"{r['raw_max']:.3f}, {r['raw_share_over_0.05']:.0%}" if "raw_max" in r else "-"
        seen = f"{r['standardised_max']:.2f}, {r['standardised_share_over_1']:.0%}" if "standardised_max" in r else "-"
        print(
            f"| {r.get('method', '?')} | {r.get('seed', '?')} | {r['final_return']:.0f} | "
            f"{r['absorbing_endings']} of {r['transitions']} | {raw} | {seen} |"
        )
    if args.json_out:
        write_benchmark_result(args.json_out, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
