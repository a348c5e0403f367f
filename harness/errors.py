"""The error types the CLI turns into a single line on stderr: bad input (exit code 2), a
sweep stopped by a signal (exit code 130)."""

from __future__ import annotations

from typing import Any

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


def _field_of(err: Any) -> str:
    """A validation error's field as the user names it: pydantic adds validator functions and a
    union member's type to the location, which are left out."""
    loc = ".".join(str(p) for p in err["loc"] if not str(p).startswith("function-"))
    return ".".join(
        p for p in loc.split(".") if p not in {"float", "literal['adaptive','adaptive-index']", "str", "int"}
    )


def describe_validation_error(exc: ValidationError, prefix: str = "") -> str:
    """One line naming the first failing field, e.g. ``config field fmdp.gamma_f: ...``, and how
    many other fields fail (a union's members each fail the same field: that counts once)."""
    errors = exc.errors()
    err = errors[0]
    loc = _field_of(err)
    value = err.get("input")
    msg = str(err["msg"]).removeprefix("Value error, ")  # a validator's own sentence
    shown = f" (got {value!r})" if not isinstance(value, dict) and len(repr(value)) < 60 else ""
    others = list(dict.fromkeys(f for f in map(_field_of, errors) if f != loc))
    more = f"; and {len(others)} more field{'s' if len(others) > 1 else ''} ({', '.join(others)})" if others else ""
    if not loc and not prefix:  # the whole config's rule, not one field's
        return f"config: {msg}{shown}{more}"
    field = f"{prefix}{loc}" if loc else prefix.rstrip(".")
    return f"config field {field}: {msg}{shown}{more}"
