"""benchmarks/sigma_sensitivity.py: what it does when it has nothing to read."""

import subprocess
import sys

from harness import paths
from tests.conftest import cli_env


def test_nothing_in_the_cache_or_a_method_without_stage_1_is_exit_2_and_nothing_written(tmp_path):
    script = paths.CHECKOUT / "benchmarks" / "sigma_sensitivity.py"
    out = tmp_path / "shares.json"
    for args, expected in (
        # an empty home: no demonstrations, no f-MDPs
        (["--settings", "hopper", "--methods", "ours", "--seeds", "0", "1"], "none of the 2 (setting, method, seed)"),
        (["--settings", "hopper", "--methods", "gail"], "invalid choice: 'gail'"),  # no f-MDPs to weigh by
    ):
        done = subprocess.run(
            [sys.executable, str(script), *args, "--json-out", str(out)],
            capture_output=True,
            text=True,
            env=cli_env(tmp_path),
            timeout=120,
        )
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()  # argparse's own error comes after its usage
        assert len(lines) == 1 or "invalid choice" in expected, done.stderr
        assert "error:" in lines[-1] and expected in lines[-1], done.stderr
        assert done.stdout == "" and not out.exists()
