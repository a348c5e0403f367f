"""The configuration reference (docs/CONFIG.md), generated from the pydantic models: every field
of a trial and of a sweep spec, its type, its default and its docstring.

    python -m harness.reference > docs/CONFIG.md      (``make docs``)

A test checks that the committed file is what this prints, so it never goes stale.
"""

from __future__ import annotations

import ast
import inspect
import sys
import textwrap
import types
from typing import Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from algos.trial import TrialConfig
from harness.config import SweepSpec


def field_docs(model: type[BaseModel]) -> dict[str, str]:
    """Each field's docstring (the string literal under its declaration), through the model's
    bases, read from the source."""
    docs: dict[str, str] = {}
    for cls in reversed(model.__mro__):
        if not (isinstance(cls, type) and issubclass(cls, BaseModel)) or cls is BaseModel:
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
        except (OSError, TypeError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for stmt, nxt in zip(body, body[1:]):
            if (
                isinstance(stmt, ast.AnnAssign)
                and isinstance(stmt.target, ast.Name)
                and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)
            ):
                docs[stmt.target.id] = inspect.cleandoc(nxt.value.value)
    return docs


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in get_args(annotation) for m in _models_in(a)]


def _type(annotation: Any) -> str:
    origin, args = get_origin(annotation), get_args(annotation)
    if annotation is type(None):
        return "null"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return f"section [{annotation.__name__}](#{annotation.__name__.lower()})"
    if origin is Literal:
        return " | ".join(f"`{a}`" for a in args)
    if origin in (Union, types.UnionType):
        return " or ".join(_type(a) for a in args)
    if origin is tuple:
        return f"list of {_type(args[0])}"
    if origin is list:
        return f"list of {_type(args[0])}" if args else "list"
    if origin is dict:
        return f"mapping of {_type(args[0])} to {_type(args[1])}" if args else "mapping"
    if getattr(annotation, "__metadata__", None) is not None:  # Annotated[str, validator]
        return _type(args[0])
    return getattr(annotation, "__name__", str(annotation))


def _default(info: FieldInfo) -> str:
    if info.default is PydanticUndefined and info.default_factory is None:
        return "required"
    value = info.get_default(call_default_factory=True)
    if isinstance(value, BaseModel):
        return "its defaults"
    if isinstance(value, tuple):
        value = list(value)
    if value is None:
        return "none"
    return f"`{value!r}`"


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _section(model: type[BaseModel], seen: list[type[BaseModel]]) -> list[str]:
    docs = field_docs(model)
    lines = [f"### {model.__name__}", "", _cell(inspect.cleandoc(model.__doc__ or "")), ""]
    lines += ["| field | type | default | what it is |", "|---|---|---|---|"]
    nested: list[type[BaseModel]] = []
    for name, info in model.model_fields.items():
        what = docs.get(name) or info.description or ""
        lines.append(f"| `{name}` | {_cell(_type(info.annotation))} | {_cell(_default(info))} | {_cell(what)} |")
        nested += [m for m in _models_in(info.annotation) if m not in seen and m not in nested]
    seen += nested
    out = lines + [""]
    for m in nested:
        out += _section(m, seen)
    return out


def config_reference() -> str:
    """The markdown of docs/CONFIG.md."""
    seen: list[type[BaseModel]] = [TrialConfig, SweepSpec]
    head = [
        "# Configuration reference",
        "",
        "Generated from the pydantic models by `make docs` (`python -m harness.reference`); do not edit.",
        "A trial (`harness train`, a sweep spec's `base` and `grid`) is a [TrialConfig](#trialconfig);",
        "a sweep spec (`harness sweep SPEC.yaml`) is a [SweepSpec](#sweepspec). A grid or profile names",
        "a nested field with dots, e.g. `fmdp.gamma_f` or `weights.sigma`.",
        "",
        "## A trial",
        "",
    ]
    trial = _section(TrialConfig, seen)
    spec = _section(SweepSpec, seen)
    return "\n".join(head + trial + ["## A sweep spec", ""] + spec).rstrip() + "\n"


def all_fields() -> dict[str, list[str]]:
    """Every model the reference covers, with its fields (for the test that each appears)."""
    out: dict[str, list[str]] = {}
    todo: list[type[BaseModel]] = [TrialConfig, SweepSpec]
    while todo:
        m = todo.pop()
        if m.__name__ in out:
            continue
        out[m.__name__] = list(m.model_fields)
        todo += [n for info in m.model_fields.values() for n in _models_in(info.annotation)]
    return out


if __name__ == "__main__":
    sys.stdout.write(config_reference())
