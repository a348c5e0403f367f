"""The CLI surface others rely on: --help everywhere, settings JSON, the demo spec, the UI server."""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import time
import typing
import urllib.request
from pathlib import Path

import pytest
import yaml

from harness.cli import DEMO_SPEC, build_parser
from tests.conftest import cli_env

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    "cmd",
    [[], ["demo"], ["settings"], ["demos", "build"], ["demos", "list"], ["feasibility"], ["train"], ["sweep"], ["ui"]],
)
def test_every_subcommand_has_help(cmd, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([*cmd, "--help"])
    assert exc.value.code == 0
    assert "usage: harness" in capsys.readouterr().out


def test_settings_json(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "harness.cli", "settings", "--json"],
        capture_output=True,
        text=True,
        env=cli_env(tmp_path),
        timeout=60,
    )
    assert proc.returncode == 0
    (pm,) = [s for s in json.loads(proc.stdout) if s["name"] == "pointmass"]
    assert pm["imitator"]["gym_id"] == "feas/PointMass-imitator-v0"
    labels = {d["name"]: (d["count"], d["feasible"]) for d in pm["demonstrators"]}
    assert labels == {"rotated": (10, True), "weak": (10, True), "fast": (100, False), "ghost": (100, False)}
    # each setting's option fragments with their reasons (algos.presets)
    assert pm["label_free"]["options"] == {"fmdp": {"gamma_f": 0.99}} and pm["label_free"]["reason"]
    assert pm["budget"]["options"]["gaifo"]["steps"] == 150_000 and pm["budget"]["evidence"]
    import gymnasium as gym

    for d in pm["demonstrators"]:
        gym.make(d["gym_id"]).reset(seed=0)


def test_demos_list_measures_each_built_demonstrator_against_the_imitators_ceiling(harness_home, capsys):
    """Count, how many end before the horizon, return against the ceiling, content hash; a
    demonstrator not built is listed as such."""
    import numpy as np

    from algos.demonstrations import DemonstrationSet
    from algos.experts import imitator_ceiling
    from algos.pipeline import demonstration_path
    from envs import get_setting
    from harness import paths
    from harness.cli import main

    setting = get_setting("pointmass")
    demonstration_path(paths.data_dir(), "pointmass", "ghost", 0).unlink()
    assert main(["demos", "list", "pointmass", "--json"]) == 0
    rows = {r["demonstrator"]: r for r in json.loads(capsys.readouterr().out)}
    assert list(rows) == [d.name for d in setting.demonstrators]
    assert rows["ghost"]["built"] is False and "return_mean" not in rows["ghost"]
    assert all("path" not in r and r["file"] == f"pointmass/{n}.npz" for n, r in rows.items())  # no machine's path
    ceiling = imitator_ceiling(setting)
    for d in setting.demonstrators[:3]:
        r = rows[d.name]
        demos = DemonstrationSet.load(demonstration_path(paths.data_dir(), "pointmass", d.name, 0))
        rets = [t.ret for t in demos.trajectories]
        assert r["built"] and r["feasible"] == d.feasible and r["demonstrations"] == d.count == len(rets)
        assert r["return_mean"] == pytest.approx(np.mean(rets)) and r["sha256"] == demos.content_hash()
        assert r["shorter_than_horizon"] == sum(len(t) < setting.horizon for t in demos.trajectories)
        assert r["ceiling"] == pytest.approx(ceiling) and r["share_of_ceiling"] == pytest.approx(
            np.mean(rets) / ceiling
        )
    # the demonstrators' routes differ, and so do their returns
    assert len({round(rows[n]["return_mean"], 6) for n in ("rotated", "weak", "fast")}) == 3
    assert main(["demos", "list", "pointmass"]) == 0
    table = capsys.readouterr().out
    assert "| pointmass | ghost | infeasible | not built |" in table
    r = rows["rotated"]
    assert f"| {r['demonstrations']} ({r['shorter_than_horizon']}) | {r['return_mean']:.1f} +- " in table
    assert f"{r['share_of_ceiling']:.0%} of {ceiling:.4g} |" in table and r["sha256"][:12] in table


def test_demo_yaml_is_the_embedded_demo_spec():
    assert yaml.safe_load((ROOT / "sweeps" / "demo.yaml").read_text()) == DEMO_SPEC


@pytest.mark.parametrize("spec", sorted(p.name for p in (ROOT / "sweeps").glob("*.yaml")))
def test_every_committed_sweep_spec_validates(spec):
    from harness.config import load_sweep_spec

    assert load_sweep_spec(ROOT / "sweeps" / spec).trials()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _serving_on(port: int) -> list[int]:
    """The processes whose command line names ``--port PORT`` (harness ui and MLflow's server)."""
    import os

    out = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if any(a == b"--port" and b == str(port).encode() for a, b in zip(args, args[1:], strict=False)):
            out.append(int(pid))
    return out


def test_ui_serves_on_loopback_and_a_sigterm_stops_it_with_its_server(tmp_path):
    """``harness ui`` answers on 127.0.0.1; a SIGTERM to it alone (what pkill or a service manager
    sends) stops MLflow's server and its worker with it."""
    import os
    import signal

    port = _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "harness.cli", "ui", "--port", str(port)],
        env=cli_env(tmp_path),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 90
        body = None
        while time.time() < deadline and body is None:
            try:
                body = urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=2).read()
            except OSError:
                time.sleep(0.5)
        assert body is not None, "MLflow UI did not answer"
        assert len(_serving_on(port)) >= 2  # harness ui and the server it started
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 128 + signal.SIGTERM
        deadline = time.time() + 20
        while _serving_on(port) and time.time() < deadline:
            time.sleep(0.5)
        assert _serving_on(port) == []
    finally:
        for pid in _serving_on(port):
            os.kill(pid, signal.SIGKILL)
        proc.wait(timeout=30)


def _closed_set_options():
    """Every option of every subcommand whose values form a closed set in the config schemas."""
    from harness.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = {}
    for name, p in sub.choices.items():
        for a in p._actions:
            if a.choices and a.option_strings:
                out[(name, a.option_strings[-1])] = (p, a)
    return out


def test_every_closed_set_option_lists_its_choices_in_its_help():
    from algos.config import BACKBONES, FmdpConfig, WeightConfig
    from algos.trial import METHODS

    found = _closed_set_options()
    expected = {
        ("feasibility", "--metric"): set(typing.get_args(FmdpConfig.model_fields["metric"].annotation)),
        ("feasibility", "--conditioning"): set(typing.get_args(FmdpConfig.model_fields["conditioning"].annotation)),
        ("feasibility", "--rl"): set(typing.get_args(FmdpConfig.model_fields["rl"].annotation)),
        ("feasibility", "--distance"): set(typing.get_args(WeightConfig.model_fields["distance"].annotation)),
        ("train", "--method"): set(METHODS),
        ("train", "--backbone"): set(BACKBONES),
        ("train", "--imitation"): {"gaifo", "goal_vae", "sail", "dcc"},
    }
    for key, values in expected.items():
        parser, action = found[key]
        assert set(action.choices) == values, key
        help_text = parser.format_help()
        assert "{" + ",".join(action.choices) + "}" in help_text, key


def test_version_and_a_closed_pipe(capsys):
    from harness.cli import _version, main

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"harness {_version()}" != "harness unknown"
    # `harness settings | head -1`: the reader goes away; no BrokenPipeError traceback
    shell = f"{sys.executable} -m harness.cli settings | head -1"
    proc = subprocess.run(["bash", "-c", "set -o pipefail; " + shell], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr and proc.stdout.count("\n") == 1
