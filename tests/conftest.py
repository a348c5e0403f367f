"""Shared fixtures: a real local Ray (2 CPUs, 127.0.0.1) per test process, an isolated harness home."""

from __future__ import annotations

import argparse
import functools
import os
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import pytest

os.environ.setdefault("PYTHONWARNINGS", "ignore::DeprecationWarning")
# One thread per test process, as the harness gives each trial and actor: make test's two workers
# share two cores, and torch's default of a thread per core made each wait on the other's (a
# 1 s SAC f-MDP test took 46 s beside a Ray sweep in the other worker).
os.environ.setdefault("OMP_NUM_THREADS", "1")


def pytest_configure(config: pytest.Config) -> None:
    import torch

    torch.set_num_threads(1)


def _expected_minutes(item: pytest.Item) -> float:
    marker = item.get_closest_marker("expensive")
    return 0.0 if marker is None else float(marker.kwargs.get("minutes", 1.0))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The files that take longest first (the sum of their tests' expected minutes), each file's
    tests together and in their order: with ``make test``'s two workers (pytest-xdist, a file per
    worker at a time) the long files then run beside the many short ones instead of last, and
    module fixtures start once. xdist keeps this order only with ``--no-loadscope-reorder``; by
    default it hands out the files with the most tests first, which left the demo's claim test
    (one test, the longest) to run near the end."""
    cost: dict[str, float] = {}
    for item in items:
        cost[item.module.__name__] = cost.get(item.module.__name__, 0.0) + _expected_minutes(item)
    order = {name: i for i, name in enumerate(dict.fromkeys(item.module.__name__ for item in items))}
    items.sort(key=lambda it: (-cost[it.module.__name__], order[it.module.__name__]))


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray per test process, started by the first test that asks (about 7 s of CPU each
    start) and shut down at the end of the session."""
    import ray

    from harness.localray import init_local

    init_local(2, log_to_driver=False, runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})
    yield ray
    ray.shutdown()


def benchmark_module(name: str) -> ModuleType:
    """The script ``benchmarks/<name>.py``, imported as a module (benchmarks/ is not a package)."""
    import importlib.util

    from harness import paths

    spec = importlib.util.spec_from_file_location(name, paths.CHECKOUT / "benchmarks" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def point_home_at(home: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Point every harness path of this process (demonstrations, MLflow sqlite, Tune storage,
    the f-MDP cache, logs) into ``home``, which need not exist."""
    from harness import paths

    monkeypatch.setattr(paths, "ROOT", home)
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.setenv("HARNESS_DATA", str(home / "data"))
    monkeypatch.setenv("HARNESS_TUNE_STORAGE", str(home / "tune"))
    monkeypatch.setenv("HARNESS_FMDP_CACHE", str(home / "fmdp-cache"))
    return home


def leaf_parsers(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    """The parsers of every leaf command under ``parser`` (those without subcommands)."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield parser
        return
    for child in subs[0].choices.values():
        yield from leaf_parsers(child)


def _process_folder(prefix: str) -> Path:
    """A new temporary folder that this test process removes at its exit."""
    import atexit
    import shutil
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix=prefix))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


@functools.cache
def _empty_store() -> Path:
    """An empty MLflow sqlite store, created by MLflow in this test process (removed at its exit)."""
    from mlflow.tracking import MlflowClient

    folder = _process_folder("mlflow-store-")
    MlflowClient(f"sqlite:///{folder / 'mlflow.db'}").search_experiments()  # MLflow creates its tables
    return folder / "mlflow.db"


def seed_store(home: Path) -> Path:
    """The empty MLflow store at ``home``/mlruns/mlflow.db that the harness's first run there would
    create, copied from one that MLflow created once in this test process: a new store runs MLflow's
    schema migrations, about 5 s of CPU, which every test that tracks would otherwise repeat.
    Returns ``home``. Tests of a home without a store (or of nothing written) leave it out."""
    import shutil

    store = home / "mlruns" / "mlflow.db"
    if not store.exists():
        store.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(_empty_store(), store)
    return home


@functools.cache
def _pointmass_demos() -> Path:
    """The point mass's demonstrations (draw 0), built once in this test process (removed at its exit)."""
    from algos.pipeline import build_demonstrations
    from envs import get_setting

    folder = _process_folder("pointmass-demos-")
    build_demonstrations(get_setting("pointmass"), folder)
    return folder / "pointmass"


def seed_pointmass_demos(data: Path) -> None:
    """The point mass's demonstrations under ``data`` as its first use there would build them,
    copied from one build in this test process (about 1.7 s of CPU a build)."""
    import shutil

    if not (data / "pointmass").exists():
        shutil.copytree(_pointmass_demos(), data / "pointmass")


@pytest.fixture
def harness_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Every harness path in tmp_path, with an empty MLflow store there (``seed_store``) and the
    point mass's demonstrations (``seed_pointmass_demos``)."""
    home = seed_store(point_home_at(tmp_path, monkeypatch))
    seed_pointmass_demos(home / "data")
    return home


def cli_env(home: Path) -> dict[str, str]:
    """Environment for a ``harness`` subprocess whose files all land under ``home``."""
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    env.update(
        {
            "HARNESS_HOME": str(home),
            "HARNESS_DATA": str(home / "data"),
            "HARNESS_TUNE_STORAGE": str(home / "tune"),
            "HARNESS_FMDP_CACHE": str(home / "fmdp-cache"),
            "RAY_ADDRESS": "",
        }
    )
    return env


def assert_benchmark_refuses(script: str, args: list[str], out: Path, home: Path, expected: str) -> None:
    """``benchmarks/SCRIPT.py ARGS --json-out OUT`` in a subprocess whose files all land under
    ``home`` refuses with exit 2 and one error line holding ``expected`` (argparse's own error comes
    after its usage), and writes nothing: no output, no ``out``."""
    import subprocess
    import sys

    from harness import paths

    done = subprocess.run(
        [sys.executable, str(paths.CHECKOUT / "benchmarks" / f"{script}.py"), *args, "--json-out", str(out)],
        capture_output=True,
        text=True,
        env=cli_env(home),
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 or "invalid choice" in expected, done.stderr
    assert "error:" in lines[-1] and expected in lines[-1], done.stderr
    assert done.stdout == "" and not out.exists()


def run_cli(
    args: list[str], home: Path, timeout: float = 600, env: dict[str, str] | None = None, cwd: Path | None = None
):
    """Run ``harness ARGS`` in a subprocess whose files all land under ``home`` (``env``: variables
    set on top of that environment; ``cwd``: its working folder, else this process's)."""
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "harness.cli", *args],
        capture_output=True,
        text=True,
        env={**cli_env(home), **(env or {})},
        timeout=timeout,
        cwd=cwd,
    )


def write_results_folder(folder: Path, trials: list[dict], ceilings: dict[str, float]) -> Path:
    """``folder/trials.json`` as ``harness sweep --results`` writes it, holding ``trials`` (each
    {"trial": config, "final_return": ..., ...}); the folder, for a benchmark script to read."""
    import json

    folder.mkdir(parents=True)
    body = {
        "experiment": folder.name,
        "description": "",
        "git_commit": "0" * 40,
        "demonstrations": {},
        "ceilings": ceilings,
        "trials": trials,
    }
    (folder / "trials.json").write_text(json.dumps(body))
    return folder


class Stop(Exception):
    """Raised from a learner's evaluation callback to stop it there (the checkpoint tests)."""


@pytest.fixture(scope="session")
def rotated_and_ghost():
    """4 scripted demonstrations each of the point mass's rotated (feasible) and ghost (not)."""
    from algos.experts import scripted_demonstrations
    from envs import get_setting

    setting = get_setting("pointmass")
    out = {}
    for name in ("rotated", "ghost"):
        d = setting.demonstrator(name)
        out[name] = scripted_demonstrations(d.variant.make(), setting.name, name, d.expert["route"], 4, seed=0)
    return out
