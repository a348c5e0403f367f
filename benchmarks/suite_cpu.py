"""Where a command's CPU goes, by kind of process: the test suite's cost, or a sweep's.

Runs COMMAND and, until it ends, reads /proc twice a second: every process's CPU time (user +
system) and its name (Ray names its workers ``ray::IDLE``, then ``ray::ImplicitFunc.train`` for a
Tune trial, ``ray::FmdpActor`` for an f-MDP actor, a title cut short counting as its full name;
the rest by their command line). Prints each kind's CPU seconds, how many of its processes
started while the command ran, and its share, beside the command's wall time and the machine's
busy share over it. Every process on the machine is counted, also those that are not the
command's (on a shared machine, a kernel thread or someone else's job shows as its own kind);
a process that lives less than half a second may be missed. Linux only. Usage:

    .venv/bin/python benchmarks/suite_cpu.py [--json-out FILE] -- COMMAND [ARG ...]

for instance ``-- .venv/bin/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder``
(``make test``'s command).
Exits with the command's exit code.
"""

from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
import time
from pathlib import Path

from harness.provenance import write_benchmark_result

TICK = os.sysconf("SC_CLK_TCK")
KINDS = (
    ("exec(eval(sys.stdin.readline()))", "pytest-xdist worker"),
    ("harness.cli", "harness (CLI subprocess)"),  # before pytest: its arguments name pytest's folders
    ("pytest", "pytest"),
    ("gcs_server", "ray gcs_server"),
    ("raylet", "ray raylet"),
    ("log_monitor", "ray log_monitor"),
    ("dashboard", "ray dashboard"),
    ("runtime_env_agent", "ray runtime_env_agent"),
    ("monitor.py", "ray monitor"),
    ("default_worker", "ray worker (starting)"),
    ("mlflow", "mlflow"),
    ("chrom", "browser"),
)
"""(command-line fragment, kind) for processes Ray does not name: the first fragment that occurs."""


def kind(cmdline: str, comm: str) -> str:
    """A process's kind: Ray's name for its worker (``ray::FmdpActor.score`` is ``ray::FmdpActor``),
    else the kind of the first of KINDS' fragments in its command line, else its executable's name."""
    if cmdline.startswith("ray::"):
        return cmdline.split()[0].split(".")[0]
    for fragment, name in KINDS:
        if fragment in cmdline:
            return name
    return comm


def busy_ticks() -> tuple[int, int]:
    """The machine's (busy, total) CPU ticks since boot."""
    fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    idle = fields[3] + fields[4]
    return sum(fields) - idle, sum(fields)


def sample(seen: dict[tuple[str, str], tuple[str, float]], parents: dict[str, str] | None = None) -> None:
    """Record every live process's kind and CPU seconds, keyed by (pid, start time); with
    ``parents``, also each process's parent pid (``descends``)."""
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:  # it ended meanwhile
            continue
        comm = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2 :].split()
        cpu = (int(fields[11]) + int(fields[12])) / TICK
        seen[(pid, fields[19])] = (kind(cmdline.strip(), comm), cpu)  # a worker's last name counts
        if parents is not None:
            parents[pid] = fields[1]


def descends(pid: str, root: str, parents: dict[str, str]) -> bool:
    """Whether process ``pid`` is ``root`` or was started under it (by the parents ``sample`` saw)."""
    seen: set[str] = set()
    while pid not in seen:
        if pid == root:
            return True
        seen.add(pid)
        pid = parents.get(pid, "0")
    return False


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json-out", help="write the table here (with the command and commit)")
    ap.add_argument("command", nargs=argparse.REMAINDER, help="-- COMMAND [ARG ...]")
    args = ap.parse_args()
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        print("suite_cpu: error: no command to run (give it after --)", file=sys.stderr)
        return 2
    seen: dict[tuple[str, str], tuple[str, float]] = {}
    sample(seen)
    before = dict(seen)  # what ran before the command counts only for what it used after
    busy0, total0 = busy_ticks()
    start = time.monotonic()
    proc = subprocess.Popen(command)
    while proc.poll() is None:
        sample(seen)
        time.sleep(0.5)
    wall = time.monotonic() - start
    busy1, total1 = busy_ticks()
    per_kind: dict[str, list[float]] = collections.defaultdict(lambda: [0.0, 0])
    for key, (name, cpu) in seen.items():
        used = cpu - before[key][1] if key in before else cpu
        per_kind[name][0] += used
        per_kind[name][1] += key not in before
    for name in [n for n in per_kind if n.startswith("ray::")]:  # a title cut short: its full name's
        longer = [n for n in per_kind if n != name and n.startswith(name)]
        if longer:
            full = per_kind[max(longer, key=len)]
            cpu, n = per_kind.pop(name)
            full[0], full[1] = full[0] + cpu, full[1] + n
    total = sum(c for c, _ in per_kind.values())
    rows = [
        {"kind": name, "cpu_s": round(cpu, 1), "processes": int(n), "share": round(cpu / total, 3)}
        for name, (cpu, n) in sorted(per_kind.items(), key=lambda kv: -kv[1][0])
        if cpu >= 1.0
    ]
    busy = (busy1 - busy0) / max(total1 - total0, 1)
    print(f"\n{' '.join(command)}: exit {proc.returncode}, {wall:.0f} s wall, machine busy {busy:.0%}")
    print(f"{'kind':<28} {'CPU s':>8} {'procs':>6} {'share':>6}")
    for r in rows:
        print(f"{r['kind']:<28} {r['cpu_s']:8.1f} {r['processes']:6d} {r['share']:6.1%}")
    if args.json_out:
        body = {
            "wall_s": round(wall, 1),
            "exit": proc.returncode,
            "machine_busy": round(busy, 3),
            "cpus": os.cpu_count(),
        }
        write_benchmark_result(args.json_out, {**body, "rows": rows})
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
