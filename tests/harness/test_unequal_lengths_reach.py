"""benchmarks/unequal_lengths.py: which scored pieces D's rule for unequal lengths can change."""

import dataclasses

from algos.demonstrations import DemonstrationSet, Trajectory
from algos.pipeline import demonstration_path
from harness import paths
from tests.conftest import assert_benchmark_refuses, benchmark_module


def _cut(tr: Trajectory, n: int) -> Trajectory:
    """The first n transitions of tr (a demonstration that ended early)."""
    return Trajectory(tr.observations[: n + 1], tr.states[: n + 1], tr.actions[:n], tr.rewards[:n])


def test_only_pieces_shorter_than_the_full_horizon_are_counted(harness_home):
    reach = benchmark_module("unequal_lengths").reach
    rows = {r["method"]: r for r in reach("pointmass")}
    assert list(rows) == ["ours", "ours-paper", "ours-tuned"]
    for r in rows.values():  # every point-mass route runs the whole 50 steps
        assert r["short_pieces"] == 0 and r["full_horizon"] == [50]
        assert all(d["shortest"] == 50 and d["pieces"] == d["demonstrations"] for d in r["demonstrators"].values())

    # two of ghost's routes end early: 20 transitions (under D's 50-step horizon) and 49
    path = demonstration_path(paths.data_dir(), "pointmass", "ghost", 0)
    ghost = DemonstrationSet.load(path)
    cut = (_cut(ghost.trajectories[0], 20), _cut(ghost.trajectories[1], 49), *ghost.trajectories[2:])
    dataclasses.replace(ghost, trajectories=cut).save(path)
    rows = {r["method"]: r for r in reach("pointmass")}
    for method, r in rows.items():
        assert r["demonstrators"]["ghost"]["short_pieces"] == 2 and r["short_pieces"] == 2, method
        assert r["demonstrators"]["ghost"]["shortest"] == 20
        assert r["demonstrators"]["rotated"]["short_pieces"] == 0
    assert rows["ours"]["demonstrations_sha256"]["ghost"] != ghost.content_hash()
    assert reach("hopper") == []  # not built here: no rows


def test_nothing_built_or_an_unknown_setting_is_one_error_line_exit_2_and_nothing_written(tmp_path):
    out = tmp_path / "reach.json"
    for args, expected in (  # an empty home: nothing is built there
        (["--settings", "hopper", "swimmer", "--draw", "3"], "harness demos build hopper swimmer --draw 3"),
        (["--settings", "nosuch"], "invalid choice: 'nosuch'"),
    ):
        assert_benchmark_refuses("unequal_lengths", args, out, tmp_path, expected)
