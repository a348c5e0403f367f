"""The error types the CLI turns into a single line on stderr: bad input (exit code 2), a
sweep stopped by a signal (exit code 130)."""

from __future__ import annotations

from pydantic import ValidationError


class UsageError(Exception):
    """Bad input from the user: a config field, a setting name, a file."""


class SweepStopped(Exception):
    """Tune ended the sweep before every trial had: Ctrl-C (SIGINT) reached the driver, which
    Tune takes as "save the experiment and stop" (as it takes SIGUSR1, which is told apart only
    where it left trials unstarted). Nothing of the analysis is
    written: the results file keeps what ``--results`` wrote as trials finished (marked
    incomplete) and the analysis run is closed KILLED; ``--resume`` goes on."""

    def __init__(self, experiment: str, finished: int, total: int) -> None:
        super().__init__(f"sweep {experiment!r} stopped before its end, {finished} of {total} trials finished")
        self.experiment, self.finished, self.total = experiment, finished, total


def describe_validation_error(exc: ValidationError, prefix: str = "") -> str:
    """One line naming the first failing field, e.g. ``config field fmdp.gamma_f: ...``."""
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"] if not str(p).startswith("function-"))
    # pydantic adds the union member's type to the location; keep only the user's field names
    loc = ".".join(
        p for p in loc.split(".") if p not in {"float", "literal['adaptive','adaptive-index']", "str", "int"}
    )
    value = err.get("input")
    msg = str(err["msg"]).removeprefix("Value error, ")  # a validator's own sentence
    shown = f" (got {value!r})" if not isinstance(value, dict) and len(repr(value)) < 60 else ""
    more = f"; and {len(exc.errors()) - 1} more" if len(exc.errors()) > 1 else ""
    if not loc and not prefix:  # the whole config's rule, not one field's
        return f"config: {msg}{shown}{more}"
    field = f"{prefix}{loc}" if loc else prefix.rstrip(".")
    return f"config field {field}: {msg}{shown}{more}"
