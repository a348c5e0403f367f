"""benchmarks/sweep_resources.py: its refusals of bad input, and the process tree it counts."""

from __future__ import annotations

import subprocess
import sys

import pytest

from harness import paths

SCRIPT = paths.CHECKOUT / "benchmarks" / "sweep_resources.py"


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--variant", "one"], "expected NAME=JSON"),
        (["--variant", "a={", "--variant", "b={}"], "not JSON"),
        (["--variant", 'a={"max_actors": 0}', "--variant", "b={}"], "max_actors"),
        (["--variant", "a={}"], "at least two variants"),
        (["--repeats", "0"], "--repeats 0"),
        (["--base", "[1]"], "JSON object"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, needle):
    out = tmp_path / "r.json"
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), *args, "--json-out", str(out)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and needle in proc.stderr, proc.stderr
    assert not out.exists()


def test_a_process_descends_from_its_ancestors_only():
    sys.path.insert(0, str(paths.CHECKOUT / "benchmarks"))
    try:
        from suite_cpu import descends
    finally:
        sys.path.pop(0)
    parents = {"10": "1", "11": "10", "12": "11", "20": "1", "30": "31", "31": "30"}
    assert descends("12", "10", parents) and descends("10", "10", parents)
    assert not descends("20", "10", parents) and not descends("10", "11", parents)
    assert not descends("30", "10", parents)  # a loop in stale parents ends
    assert not descends("99", "10", parents)  # a process never seen
