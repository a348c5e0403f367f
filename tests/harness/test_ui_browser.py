"""The MLflow UI in a real browser: `harness ui` on a store holding a small sweep's runs (logged by
the sweep's own logger and analysis), the page `harness ui` prints loaded in headless Chromium.
Skipped where Chromium is absent (Debian: the `chromium` package)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from types import SimpleNamespace

import pytest

from tests.conftest import cli_env

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine")


def _log_small_sweep() -> str:
    """Two methods x two seeds through MlflowTrialLogger, the analysis run's mean curves through
    log_analysis, as a sweep logs them; returns the experiment id."""
    from harness.analysis import mean_curves
    from harness.config import make_trial_config
    from harness.results import TrialRecord
    from harness.tracking import MlflowTrialLogger, ensure_experiment, log_analysis, start_parent_run

    exp = ensure_experiment("ui-check")
    parent = start_parent_run(exp, "ui-check", {"n_trials": 4})
    logger = MlflowTrialLogger(exp, parent, {})
    records = []
    for i, (method, seed) in enumerate((m, s) for m in ("ours", "gail") for s in (0, 1)):
        cfg = make_trial_config({"setting": "pointmass", "method": method, "seed": seed})
        trial = SimpleNamespace(trial_id=f"t{i}", config={"trial": cfg.model_dump(mode="json")})
        logger.on_trial_start(0, [], trial)
        curve = [(step, (3.0 if method == "ours" else 2.0) * step / 1000 + 0.1 * seed) for step in range(0, 1001, 200)]
        for step, ret in curve:
            final = {"eval/final_return": ret, "done": True} if step == 1000 else {}
            logger.on_trial_result(0, [], trial, {"eval/return": ret, "env_steps": step, **final})
        logger.on_trial_complete(0, [], trial)
        records.append(TrialRecord("pointmass", method, seed, final_return=curve[-1][1], curve=curve))
    log_analysis(parent, {}, "| table |", None, mean_curves(records))
    return exp


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _text(url: str) -> str:
    """The page's text once its scripts ran (Chromium's --dump-dom), tags and styles removed."""
    assert CHROMIUM is not None
    dom = subprocess.run(
        [
            CHROMIUM,
            "--headless=new",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-dev-shm-usage",
            "--virtual-time-budget=25000",
            "--dump-dom",
            url,
        ],
        capture_output=True,
        text=True,
        timeout=180,
    ).stdout
    dom = re.sub(r"<style.*?</style>", " ", dom, flags=re.S)
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", dom))


@pytest.mark.expensive(minutes=2)
def test_the_page_harness_ui_prints_shows_the_runs_and_their_learning_curves(tmp_path, monkeypatch):
    from tests.conftest import point_home_at

    point_home_at(tmp_path, monkeypatch)
    exp = _log_small_sweep()
    port = free_port()
    ui = subprocess.Popen(
        [sys.executable, "-m", "harness.cli", "ui", "--port", str(port)],
        env=cli_env(tmp_path),
        stdout=subprocess.PIPE,
        stderr=(tmp_path / "ui.err").open("w"),
        text=True,
        start_new_session=True,
    )
    try:
        assert ui.stdout is not None
        printed = [ui.stdout.readline() for _ in range(2)]
        url = next(line.split(": ", 1)[1].strip() for line in printed if line.strip().startswith("ui-check:"))
        assert url == f"http://127.0.0.1:{port}/#/experiments/{exp}/runs?compareRunsMode=CHART"
        deadline = time.monotonic() + 240
        while True:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2).close()
                break
            except OSError:
                assert time.monotonic() < deadline, (tmp_path / "ui.err").read_text()[-3000:]
                time.sleep(1)
        text = _text(url)
        # the runs page of the experiment (not the GenAI overview), its analysis run with the
        # four trial runs under it, and charts of the mean learning curves the analysis run holds
        assert "Training runs" in text and "Send your first trace" not in text, text[:2000]
        assert "ui-check-analysis" in text and "5 matching runs" in text, text[:2000]
        sections = dict(re.findall(r"curve/(\w+) \((\d+)\) Add chart", text))
        assert sections == {"ours": "3", "gail": "3"}, text[:2000]  # mean, lower, upper of each method
    finally:
        os.killpg(ui.pid, signal.SIGTERM)
        ui.wait(timeout=30)
