"""What the command line shows while it works: its verbosity, the libraries' logs sent to a file,
and a sweep's progress.

Verbosity: 0 (``-q``) prints results only; 1 (the default) adds progress lines; 2 (``-v``) also
shows Ray's, Tune's and MLflow's own output and their warnings on the terminal. At 0 and 1 that
output goes to a log file under ``<harness home>/logs/`` (one per command), whose path the
command prints.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from datetime import datetime
from pathlib import Path
from typing import IO, Any

QUIET, NORMAL, VERBOSE = 0, 1, 2
LIBRARY_LOGGERS = ("ray", "mlflow", "alembic", "py.warnings", "filelock", "urllib3")
"""The loggers whose records go to the log file (Tune's and Train's propagate to ``ray``)."""

_level = NORMAL


def set_verbosity(level: int) -> None:
    global _level
    _level = max(QUIET, min(VERBOSE, level))


def verbosity() -> int:
    return _level


def bar_disabled() -> bool | None:
    """tqdm's ``disable``: off under ``-q``, else on where the output is a terminal."""
    return True if _level < NORMAL else None


def info(message: str, file: IO[str] | None = None) -> None:
    """A progress or status line: shown unless ``-q``."""
    if _level >= NORMAL:
        print(message, file=file or sys.stdout, flush=True)


def log_path(command: str) -> Path:
    """A log file's path for one command: ``<harness home>/logs/<command>-<time>.log``."""
    from harness import paths

    folder = paths.ROOT / "logs"
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in command)
    return folder / f"{safe}-{stamp}.log"


_terminal: tuple[IO[str], Path | None] | None = None
_library_handler: logging.Handler | None = None


def terminal() -> tuple[IO[str], Path | None]:
    """Where progress lines go while ``library_output`` holds stdout, and its log file."""
    return _terminal if _terminal is not None else (sys.stdout, None)


class _FileHandler(logging.FileHandler):
    """A log file created (with its folder) only when the first record comes."""

    def _open(self) -> Any:
        Path(self.baseFilename).parent.mkdir(parents=True, exist_ok=True)
        return super()._open()


@contextlib.contextmanager
def library_output(
    command: str, level: int | None = None, capture_stdout: bool = True
) -> Iterator[tuple[Path | None, IO[str]]]:
    """Send Ray's, Tune's and MLflow's logs, Python warnings and (``capture_stdout``) whatever
    the libraries print, Tune's tables and banners, to a log file, for the duration (below
    ``VERBOSE``; ``level`` defaults to the command line's). Yields the file's path (None at
    ``VERBOSE``; the file exists only once something was written to it) and the terminal's
    stdout, where progress lines go (``terminal()`` gives both to code that Tune calls)."""
    global _terminal, _library_handler
    out = sys.stdout
    if (verbosity() if level is None else level) >= VERBOSE:
        _terminal = (out, None)
        try:
            yield None, out
        finally:
            _terminal = None
        return
    path = log_path(command)
    handler = _FileHandler(path, encoding="utf-8", delay=True)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    saved: list[tuple[logging.Logger, list[logging.Handler], bool]] = []
    for name in LIBRARY_LOGGERS:
        lg = logging.getLogger(name)
        saved.append((lg, list(lg.handlers), lg.propagate))
        lg.handlers = [handler]
        lg.propagate = False
    logging.captureWarnings(True)
    _terminal, _library_handler = (out, path), handler
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(warnings.catch_warnings())
            if capture_stdout:
                path.parent.mkdir(parents=True, exist_ok=True)
                stream = stack.enter_context(open(path, "a", encoding="utf-8", buffering=1))
                stack.enter_context(contextlib.redirect_stdout(stream))
            yield path, out
        finally:
            _terminal, _library_handler = None, None
            logging.captureWarnings(False)
            for lg, handlers, propagate in saved:
                lg.handlers, lg.propagate = handlers, propagate
            handler.close()


def reclaim_library_loggers() -> None:
    """Inside ``library_output``: send the libraries' loggers to its log file again. Importing
    Ray adds its own terminal handler to the ``ray`` logger; a command that imports Ray after
    ``library_output`` began calls this before it starts Ray."""
    if _library_handler is None:
        return
    for name in LIBRARY_LOGGERS:
        lg = logging.getLogger(name)
        lg.handlers, lg.propagate = [_library_handler], False


def _clock(seconds: float) -> str:
    seconds = int(max(0, seconds))
    h, rest = divmod(seconds, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


class SweepProgress:
    """A sweep's progress as plain lines (so it reads the same piped into a file): at most one
    status line per ``every`` seconds (trials done / running / pending, each running trial's
    label, env steps and latest return, an ETA from the env steps run in this process), and one line as
    each trial ends or fails. Driven by ``harness.sweep``'s Tune callback."""

    def __init__(
        self,
        budget: Callable[[dict[str, Any]], int],
        label: Callable[[dict[str, Any]], str],
        out: IO[str],
        every: float = 10.0,
        log: Path | None = None,
        clock: Callable[[], float] = time.monotonic,
        waiting: Callable[[dict[str, Any]], str] = lambda config: "stage 1",
    ) -> None:
        self.budget, self.label, self.out, self.every, self.log, self.clock = budget, label, out, every, log, clock
        self.waiting = waiting
        """What a running trial that has reported nothing yet is doing (``stage 1``, ``starting``)."""
        self.started = clock()
        self.last_line = float("-inf")
        self.steps: dict[str, int] = {}
        self.returns: dict[str, float] = {}
        self.base: dict[str, int] = {}
        """Each trial's env steps when this process first heard of it: a resumed trial's first
        report is its checkpoint's, and a trial a resumed sweep had finished ends unheard."""

    def _say(self, text: str) -> None:
        print(f"[{_clock(self.clock() - self.started)}] {text}", file=self.out, flush=True)

    def result(self, trial_id: str, steps: int | None, ret: float | None) -> None:
        if steps is not None:
            self.steps[trial_id] = int(steps)
            self.base.setdefault(trial_id, int(steps))
        if ret is not None:
            self.returns[trial_id] = float(ret)

    def ended(self, trial_id: str, config: dict[str, Any], ret: float | None, done: int, total: int) -> None:
        self.steps[trial_id] = self.budget(config)
        self.base.setdefault(trial_id, self.steps[trial_id])
        shown = f": final return {ret:.4g}" if ret is not None else ""
        self._say(f"finished {self.label(config)}{shown} ({done}/{total} done)")

    def retried(self, config: dict[str, Any], error: str, failures: int, retries: int) -> None:
        """A trial that failed and is tried again (``resources.max_failures``), from its last
        checkpoint: a lost node, a killed worker."""
        self._say(f"RETRYING {self.label(config)} from its last checkpoint (retry {failures} of {retries}): {error}")

    def failed(self, config: dict[str, Any], error: str) -> None:
        where = f"; Ray's and Tune's output: {self.log}" if self.log else ""
        self._say(f"FAILED {self.label(config)}: {error}{where}")

    def status(self, trials: list[tuple[str, str, dict[str, Any]]], force: bool = False) -> None:
        """``trials``: (trial id, Tune status, config) of every trial."""
        now = self.clock()
        if not force and now - self.last_line < self.every:
            return
        self.last_line = now
        counts = {"done": 0, "running": 0, "pending": 0, "failed": 0}
        total_steps = done_steps = ran = 0
        running: list[str] = []
        for trial_id, status, config in trials:
            budget = self.budget(config)
            total_steps += budget
            if status == "TERMINATED":
                counts["done"] += 1
                done_steps += budget
                ran += budget - self.base.get(trial_id, budget)
            elif status == "ERROR":
                counts["failed"] += 1
                total_steps -= budget
            elif status == "RUNNING":
                counts["running"] += 1
                steps = min(self.steps.get(trial_id, 0), budget)
                done_steps += steps
                ran += max(steps - self.base.get(trial_id, steps), 0)
                ret = self.returns.get(trial_id)
                if steps or ret is not None:
                    at = f" {steps:,} steps" + (f", return {ret:.4g}" if ret is not None else "")
                else:
                    at = f" {self.waiting(config)}"
                running.append(f"{self.label(config)}{at}")
            else:
                counts["pending"] += 1
        head = f"{counts['done']}/{len(trials)} done, {counts['running']} running, {counts['pending']} pending"
        if counts["failed"]:
            head += f", {counts['failed']} failed"
        rate = ran / max(now - self.started, 1e-9)  # only the steps run here: not a checkpoint's
        eta = f"; ETA {_duration((total_steps - done_steps) / rate)}" if rate > 0 and total_steps > done_steps else ""
        self._say(head + eta + ("  |  " + "  |  ".join(running) if running else ""))
