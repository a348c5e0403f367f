"""A benchmark's results file says how to remake it: its command, the commit, its rows."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys

from harness import paths
from harness.provenance import benchmark_command, git_commit, process_commit, write_benchmark_result
from tests.conftest import cli_env


def test_a_benchmark_script_writes_its_command_and_commit_beside_its_rows(tmp_path):
    out = tmp_path / "results" / "scoring.json"
    args = ["--setting", "pointmass", "--demonstrator", "rotated", "--repeats", "1", "--count", "4"]
    args += ["--raw-steps", "200", "--batches", "4", "--json-out", str(out)]
    script = paths.CHECKOUT / "benchmarks" / "scoring_throughput.py"
    done = subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, env=cli_env(tmp_path), timeout=300
    )
    assert done.returncode == 0, done.stderr
    body = json.loads(out.read_text())
    # the command as BENCHMARKS.md gives it: the script relative to the checkout, then its arguments
    assert shlex.split(body["command"]) == ["benchmarks/scoring_throughput.py", *args]
    assert body["git_commit"] == process_commit() and body["written_utc"].endswith("+00:00")
    (row,) = body["rows"]
    assert body["demonstrations"] == 4 and row["repeat"] == 0
    assert row["score_batch_4_ratio"] == row["score_batch_4_steps_per_s"] / row["raw_steps_per_s"]


def test_rows_alone_are_kept_under_rows_and_a_script_outside_the_checkout_keeps_its_path(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["/elsewhere/probe.py", "--x", "a b"])
    assert benchmark_command() == "/elsewhere/probe.py --x 'a b'"
    path = write_benchmark_result(tmp_path / "a" / "b.json", [{"k": 1}, {"k": 2}])
    body = json.loads(path.read_text())
    assert body["rows"] == [{"k": 1}, {"k": 2}] and body["command"].startswith("/elsewhere/probe.py")


def test_a_benchmark_command_names_the_checkouts_paths_relative_to_it():
    """The command a results file records names no folder of the machine that ran it: an
    absolute path inside the checkout, as script or as argument, is written relative to it."""
    root = paths.CHECKOUT
    argv = [str(root / "benchmarks" / "suite_cpu.py"), "--", str(root / ".venv" / "bin" / "python"), "-m", "pytest"]
    assert benchmark_command([*argv, "/elsewhere/f", "rel/f"]) == (
        "benchmarks/suite_cpu.py -- .venv/bin/python -m pytest /elsewhere/f rel/f"
    )


def test_a_process_records_the_commit_of_the_code_it_loaded_not_a_later_one(tmp_path, monkeypatch):
    """A trial's or a benchmark's process keeps the modules it imported: a commit made while it
    runs is not the code that ran, so the commit it records is the one of its first call, with
    ``+dirty`` where the tracked files had changes then."""

    def git(*args: str) -> str:
        done = subprocess.run(["git", *args], cwd=tmp_path, capture_output=True, text=True, check=True)
        return done.stdout.strip()

    git("init", "-q")
    git("config", "user.email", "t@example.invalid")
    git("config", "user.name", "t")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", "code.py")
    git("commit", "-qm", "first")
    first = git("rev-parse", "HEAD")
    monkeypatch.setattr(paths, "CHECKOUT", tmp_path)
    process_commit.cache_clear()
    try:
        (tmp_path / "code.py").write_text("x = 2\n")  # uncommitted when the process starts
        assert process_commit() == first + "+dirty"
        git("commit", "-qam", "second")
        assert git("rev-parse", "HEAD") != first
        assert process_commit() == first + "+dirty"  # still the code it loaded
        # a benchmark's results file, written after that commit, names the code that ran
        assert json.loads(write_benchmark_result(tmp_path / "r.json", []).read_text())["git_commit"] == first + "+dirty"
        assert git_commit() == git("rev-parse", "HEAD")
    finally:
        process_commit.cache_clear()
