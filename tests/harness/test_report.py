"""The report's pivot table (Table 2's shape: methods by the one swept value), on hand-made runs."""

from __future__ import annotations

import numpy as np

from harness.report import TrialRun, pivot_table


def run(method: str, seed: int, ret: float, **params: str) -> TrialRun:
    config = ",".join(f"{k}={v}" for k, v in sorted(params.items())) or "default"
    return TrialRun(
        run_id=f"{method}-{seed}-{config}",
        setting="swimmer",
        method=method,
        seed=seed,
        params=dict(params),
        final_return=ret,
        best_return=ret,
        curve=[(0, 0.0), (100, ret)],
        weights={},
        config=config,
    )


def test_one_swept_value_gives_methods_by_value_with_mean_and_std():
    returns = {("ours", "20"): [1.0, 3.0], ("ours", "100"): [10.0, 14.0, 12.0], ("gail", "20"): [5.0]}
    runs = [
        run(method, seed, r, demo_percentage=pct) for (method, pct), rs in returns.items() for seed, r in enumerate(rs)
    ]
    table = pivot_table(runs)
    assert table is not None
    lines = table.splitlines()
    assert lines[0] == "swimmer, final return by demo_percentage:"
    assert lines[2] == "| method | 20 | 100 |"  # numeric order, not "100" before "20"
    rows = {line.split(" | ")[0].strip("| "): line for line in lines[4:] if line.startswith("|")}
    assert rows["gail"] == "| gail | 5.00 | - |"  # one seed: the value, no spread; none: a dash
    ours = rows["ours"].strip("| ").split(" | ")
    assert ours[1] == f"{np.mean([1.0, 3.0]):.2f} +- {np.std([1.0, 3.0], ddof=1):.2f}"
    assert ours[2] == f"{np.mean([10.0, 14.0, 12.0]):.2f} +- {np.std([10.0, 14.0, 12.0], ddof=1):.2f}"


def test_no_pivot_when_nothing_or_more_than_one_thing_varies():
    assert pivot_table([run("ours", 0, 1.0), run("gail", 0, 2.0)]) is None
    two = [run("ours", 0, 1.0, demo_percentage="20", sigma="1"), run("ours", 1, 2.0, demo_percentage="50", sigma="5")]
    assert pivot_table(two) is None
    mixed = [run("ours", 0, 1.0, demo_percentage="20"), run("ours", 1, 2.0, sigma="5")]
    assert pivot_table(mixed) is None
