"""The positive control's rule (benchmarks/positive_control.py), run for real on the point mass:
what it records of a candidate reads no feasibility label."""

from __future__ import annotations

import dataclasses

import pytest

from envs import get_setting
from tests.conftest import benchmark_module


@pytest.mark.expensive(minutes=0.5)
def test_the_rule_reads_no_label_and_takes_the_consistency_of_the_score_it_weighs(ray_local, harness_home, monkeypatch):
    """Every demonstrator's label flipped, the rows (the control's rank and share, the
    consistency, every weight and distance) are the same; a candidate that weighs D / E takes its
    consistency of D / E, so it differs from raw D's on the same f-MDPs."""
    control = benchmark_module("positive_control")
    setting = get_setting("pointmass")
    count = min(d.count for d in setting.demonstrators)
    candidates = {
        "raw": {"fmdp": {"steps": 1000}},
        "relative": {"fmdp": {"steps": 1000}, "weights": {"distance": "relative"}},
    }

    def rows() -> list[dict]:
        out = [control.run("pointmass", label, options, 0, count) for label, options in candidates.items()]
        return [{k: v for k, v in r.items() if k != "seconds"} for r in out]

    as_labelled = rows()
    flipped = dataclasses.replace(
        setting, demonstrators=tuple(dataclasses.replace(d, feasible=not d.feasible) for d in setting.demonstrators)
    )
    monkeypatch.setattr(control, "get_setting", lambda name: flipped)
    assert rows() == as_labelled
    raw, relative = as_labelled
    assert (raw["consistency_of"], relative["consistency_of"]) == ("D", "D / E")
    assert raw["mean_distance"] == relative["mean_distance"]  # the same f-MDPs' D
    assert raw["consistency"] != relative["consistency"]
    assert set(raw["mean_weight"]) == {d.name for d in setting.demonstrators} | {"imitator"}
