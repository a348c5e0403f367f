"""benchmarks/suite_cpu.py: a command's CPU by kind of process, on a command whose CPU is known."""

from __future__ import annotations

import json
import subprocess
import sys

from harness import paths

SCRIPT = paths.CHECKOUT / "benchmarks" / "suite_cpu.py"

# a parent that starts a child named mlflow by its command line (the parent spells the name in two
# pieces, so that only the child's command line holds it), which spins for 2 s of CPU; then exits 3
SPIN = "import time\nt = time.process_time()\nwhile time.process_time() - t < 2.0: pass"
PARENT = (
    "import subprocess, sys\n"
    f"subprocess.run([sys.executable, '-c', {SPIN!r}, 'mlf' + 'low-lookalike'], check=True)\n"
    "sys.exit(3)"
)


def test_the_childs_cpu_is_counted_under_its_kind_and_the_exit_code_passes_through(tmp_path):
    out = tmp_path / "cpu.json"
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--json-out", str(out), "--", sys.executable, "-c", PARENT],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 3, proc.stderr
    body = json.loads(out.read_text())
    assert body["exit"] == 3 and body["command"].startswith("benchmarks/suite_cpu.py --json-out")
    rows = {r["kind"]: r for r in body["rows"]}
    # read twice a second: the child's last half second before it exits may go unseen
    assert 1.4 <= rows["mlflow"]["cpu_s"] <= 3.0 and rows["mlflow"]["processes"] == 1, rows
    # every process on the machine counts, so under a parallel suite another kind may lead the table
    cpus = [r["cpu_s"] for r in body["rows"]]
    assert cpus == sorted(cpus, reverse=True) and body["wall_s"] >= 2.0
    assert "mlflow" in proc.stdout and "exit 3" in proc.stdout


def test_without_a_command_it_is_one_line_and_exit_2(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--json-out", str(tmp_path / "x.json")], capture_output=True, text=True
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "no command" in proc.stderr
    assert not (tmp_path / "x.json").exists()
