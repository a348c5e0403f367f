"""Every committed expert loads with no network, acts in its variant, and records its budget."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from algos.experts import POLICY_FILE, ExpertPolicy
from envs.settings import variants

EXPERTS = Path(__file__).resolve().parents[2] / "experts"
COMMITTED = sorted(p.name for p in EXPERTS.iterdir() if (p / POLICY_FILE).is_file()) if EXPERTS.is_dir() else []


@pytest.mark.skipif(not COMMITTED, reason="no committed experts yet")
@pytest.mark.parametrize("name", COMMITTED)
def test_committed_expert_loads_and_acts(name):
    variant = variants()[name]
    expert = ExpertPolicy(EXPERTS / name)
    env = variant.make()
    obs, _ = env.reset(seed=0)
    action = expert(obs)
    assert action.shape == env.action_space.shape and np.all(np.isfinite(action))
    meta = json.loads((EXPERTS / name / "meta.json").read_text())
    assert meta["steps"] > 0 and len(meta["returns"]) == 10
    assert sum(f.stat().st_size for f in (EXPERTS / name).iterdir()) < 400_000  # a SAC actor, 2x256: ~300 kB
