"""benchmarks/sigma_sensitivity.py: what it does when it has nothing to read."""

from tests.conftest import assert_benchmark_refuses


def test_nothing_in_the_cache_or_a_method_without_stage_1_is_exit_2_and_nothing_written(tmp_path):
    out = tmp_path / "shares.json"
    for args, expected in (
        # an empty home: no demonstrations, no f-MDPs
        (["--settings", "hopper", "--methods", "ours", "--seeds", "0", "1"], "none of the 2 (setting, method, seed)"),
        (["--settings", "hopper", "--methods", "gail"], "invalid choice: 'gail'"),  # no f-MDPs to weigh by
    ):
        assert_benchmark_refuses("sigma_sensitivity", args, out, tmp_path, expected)
