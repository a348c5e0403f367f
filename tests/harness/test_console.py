"""What the command line shows: progress lines at their rate with the right counts and ETA, the
libraries' output sent to a log file and put back afterwards, -q and -v on every command."""

from __future__ import annotations

import io
import logging
import re
import sys
import warnings

import pytest

from harness import console, paths
from harness.cli import build_parser, main
from tests.conftest import leaf_parsers


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _progress(out: io.StringIO, clock: Clock) -> console.SweepProgress:
    return console.SweepProgress(
        budget=lambda c: c["steps"],
        label=lambda c: f"{c['method']} seed {c['seed']}",
        out=out,
        every=10,
        clock=clock,
        waiting=lambda c: "stage 1" if c["method"] == "ours" else "starting",
    )


def test_progress_lines_come_at_their_rate_with_counts_running_trials_and_an_eta():
    out, clock = io.StringIO(), Clock()
    p = _progress(out, clock)
    cfg = {t: {"method": m, "seed": 0, "steps": 1000} for t, m in (("a", "ours"), ("b", "gail"), ("c", "oracle"))}
    table = [("a", "RUNNING", cfg["a"]), ("b", "RUNNING", cfg["b"]), ("c", "PENDING", cfg["c"])]
    p.status(table)
    p.result("a", 0, None)  # a trial's first evaluation is at step 0
    clock.t = 5
    p.result("a", 200, 1.5)
    p.status(table)  # within 10 s of the last line: nothing
    clock.t = 20
    p.result("a", 400, 2.25)
    p.status(table)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2
    # nothing reported yet: ours is in stage 1, gail (no f-MDP) is setting up its stage 2
    assert lines[0] == "[0:00] 0/3 done, 2 running, 1 pending  |  ours seed 0 stage 1  |  gail seed 0 starting"
    # 400 of 3000 steps in 20 s: 2600 left at 20 steps/s
    assert lines[1] == (
        "[0:20] 0/3 done, 2 running, 1 pending; ETA 2 min  |  ours seed 0 400 steps, return 2.25  |  gail seed 0 starting"
    )
    clock.t = 25
    p.ended("a", cfg["a"], 3.5, 1, 3)
    p.failed(cfg["b"], "RuntimeError: boom")
    p.status([("a", "TERMINATED", cfg["a"]), ("b", "ERROR", cfg["b"]), ("c", "RUNNING", cfg["c"])], force=True)
    lines = out.getvalue().splitlines()[2:]
    assert lines[0] == "[0:25] finished ours seed 0: final return 3.5 (1/3 done)"
    assert lines[1] == "[0:25] FAILED gail seed 0: RuntimeError: boom"
    # the failed trial's budget leaves the total: 1000 of 2000 done in 25 s
    assert lines[2] == "[0:25] 1/3 done, 1 running, 0 pending, 1 failed; ETA 25 s  |  oracle seed 0 starting"


def test_a_retried_trial_gets_a_line_with_its_error_and_the_retries_left():
    out, clock = io.StringIO(), Clock()
    p = _progress(out, clock)
    clock.t = 65
    p.retried({"method": "gail", "seed": 3}, "RayActorError: the node died", 1, 2)
    assert (
        out.getvalue()
        == "[1:05] RETRYING gail seed 3 from its last checkpoint (retry 1 of 2): RayActorError: the node died\n"
    )


def test_a_resumed_sweeps_finished_and_checkpointed_steps_do_not_speed_up_the_eta():
    """On --resume a trial that had finished ends at once without a report, and one resumed from
    a checkpoint first reports the checkpoint's steps: neither was run by this process."""
    out, clock = io.StringIO(), Clock()
    p = _progress(out, clock)
    cfg = {"method": "ours", "seed": 0, "steps": 1000}
    p.status([("a", "RUNNING", cfg), ("b", "RUNNING", cfg)])
    clock.t = 1
    p.ended("a", cfg, 3.0, 1, 2)  # its done marker
    p.result("b", 500, 2.0)  # its checkpoint
    clock.t = 11
    p.result("b", 600, 2.5)
    p.status([("a", "TERMINATED", cfg), ("b", "RUNNING", cfg)], force=True)
    line = out.getvalue().splitlines()[-1]
    assert line.startswith("[0:11] 1/2 done, 1 running, 0 pending; ETA 44 s  |  ours seed 0 600 steps"), line
    # 400 steps left at the 100 steps this process ran in 11 s (not at the 1600 it found done)


def test_a_trial_before_its_first_report_shows_what_it_is_doing():
    """The sweep's label for a trial that has not reported yet comes from its resolved config:
    stage 1 for the f-MDP methods, the pretraining of SAIL and DCC (whose first evaluation comes
    after it), else stage 2's set-up."""
    from harness.config import make_trial_config
    from harness.sweep import ProgressCallback

    waiting = ProgressCallback({}, 10.0, console.NORMAL)._waiting

    def trial(**fields: str) -> dict:
        return {"trial": make_trial_config({"setting": "pointmass", **fields}).model_dump(mode="json")}

    assert waiting(trial(method="ours")) == "stage 1"
    assert waiting(trial(method="ours", imitation="dcc")) == "stage 1"
    assert waiting(trial(method="dcc")) == waiting(trial(method="sail")) == "pretraining"
    assert waiting(trial(method="gail", imitation="sail")) == "pretraining"
    assert waiting(trial(method="gail")) == waiting(trial(method="oracle")) == "starting"


def test_a_trials_label_names_its_setting_where_the_grid_spans_several():
    from harness.config import make_trial_config
    from harness.sweep import ProgressCallback

    config = {
        "trial": make_trial_config({"setting": "pointmass", "method": "oracle", "seed": 3}).model_dump(mode="json")
    }
    assert ProgressCallback({}, 10.0, console.NORMAL)._label(config) == "oracle seed 3"
    assert ProgressCallback({}, 10.0, console.NORMAL, with_setting=True)._label(config) == "pointmass oracle seed 3"


def test_library_output_goes_to_the_log_file_and_is_put_back(harness_home, capsys):
    ray_logger = logging.getLogger("ray")
    before = (list(ray_logger.handlers), ray_logger.propagate)
    with console.library_output("unit", level=console.NORMAL) as (log, out):
        logging.getLogger("ray.tune").warning("tune says")
        logging.getLogger("mlflow.store").warning("mlflow says")
        warnings.warn("a library warning", UserWarning, stacklevel=1)
        print("tune's banner")
        print("a progress line", file=out)
        assert console.terminal() == (out, log)
    captured = capsys.readouterr()
    assert captured.out == "a progress line\n" and "says" not in captured.err and "warning" not in captured.err
    assert log is not None and log.parent == paths.ROOT / "logs"
    text = log.read_text()
    for line in ("tune says", "mlflow says", "a library warning", "tune's banner"):
        assert line in text
    assert (list(ray_logger.handlers), ray_logger.propagate) == before
    assert console.terminal() == (sys.stdout, None)


def test_verbose_leaves_the_libraries_output_on_the_terminal_and_writes_no_log(harness_home, capsys):
    with console.library_output("unit", level=console.VERBOSE) as (log, _):
        print("tune's banner")
    assert log is None and capsys.readouterr().out == "tune's banner\n"
    assert not (paths.ROOT / "logs").exists()


def test_nothing_logged_no_log_file(harness_home):
    with console.library_output("unit", level=console.NORMAL, capture_stdout=False) as (log, _):
        pass
    assert log is not None and not log.exists() and not (paths.ROOT / "logs").exists()


def test_every_command_takes_quiet_and_verbose():
    leaves = list(leaf_parsers(build_parser()))
    assert len(leaves) >= 10
    for leaf in leaves:
        text = leaf.format_help()
        assert re.search(r"-q, --quiet", text) and re.search(r"-v, --verbose", text), leaf.prog


@pytest.mark.parametrize("flags", [["-q", "-v"]])
def test_quiet_and_verbose_together_are_refused(flags, capsys, harness_home):
    with pytest.raises(SystemExit) as e:
        main(["settings", *flags])
    assert e.value.code == 2 and "not allowed with argument" in capsys.readouterr().err


def test_quiet_train_prints_the_result_only(harness_home, capsys):
    assert main(["train", "pointmass", "--method", "gail", "--steps", "400", "-q"]) == 0
    out = capsys.readouterr()
    assert out.out.startswith("expected return ") and out.out.count("\n") == 1
    assert out.err == ""
