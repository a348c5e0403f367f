"""benchmarks/collapse_lead.py: the rule it fixes, on results files whose falls are known."""

from __future__ import annotations

import subprocess
import sys

import pytest
from scipy import stats

from harness import paths
from tests.conftest import benchmark_module, write_results_folder

SCRIPT = paths.CHECKOUT / "benchmarks" / "collapse_lead.py"
lead = benchmark_module("collapse_lead")

CEILING = 1000.0  # a fall: more than 200 below the previous evaluation


def write_results(folder, trials):
    return write_results_folder(folder, trials, {"hopper": CEILING})


def trial(method, seed, returns, own):
    steps = [10 * (i + 1) for i in range(len(returns))]
    return {
        "trial": {"setting": "hopper", "method": method, "seed": seed, "gaifo": {"steps": steps[-1]}},
        "final_return": returns[-1],
        "best_return": max(returns),
        "mean_weights": {},
        "curve": [[s, r] for s, r in zip(steps, returns)],
        "training": {} if own is None else {lead.OWN: [[s, p] for s, p in zip(steps, own)]},
    }


def test_falls_with_the_own_pairs_low_are_found_and_the_early_quarter_is_left_out(tmp_path):
    # 40 evaluations (budget 400, the first quarter: steps 10-90 left out). Falls of more than
    # 200 at evaluations 15 and 30, each with the own-pairs P(generator) at 0.6 (else 0.9); a
    # fall at evaluation 3, in the first quarter, with 0.9; a drop of 150 at 22 (no fall).
    returns = [800.0] * 40
    returns[2:] = [500.0] * 38  # evaluation 3 (index 2) falls by 300, inside the first quarter
    returns[14:] = [200.0] * 26
    returns[21:] = [50.0] * 19
    returns[29:] = [-300.0] * 11
    own = [0.9] * 40
    own[14] = own[29] = 0.6
    folder = write_results(tmp_path / "run", [trial("gail", 0, returns, own), trial("oracle", 0, returns, None)])
    body = lead.analyse([str(folder)], "gail", lead.FALL_SHARE, lead.FROM_SHARE)
    (t,) = body["trials"]
    assert t["evaluations"] == 31  # steps 100-400
    assert [r["step"] for r in t["rows"] if r["ends_fall"]] == [150, 300]
    assert t["own_p_median_at_falls"] == pytest.approx(0.6) and t["own_p_median_elsewhere"] == pytest.approx(0.9)
    assert t["h1_p"] < 0.05
    # the lowest tenth (4 of 31): the two falls and, of the ties at 0.9, the first two; nothing
    # falls within two evaluations after any of them, so H2 finds nothing
    assert [r["step"] for r in t["rows"] if r["low"]] == [100, 110, 150, 300]
    assert t["h2_table"][0] == [0, 4] and t["h2_p"] == 1.0
    # the two evaluations before each fall see it ahead; the last two have no two after them
    ahead = [r["step"] for r in t["rows"] if r["fall_ahead"]]
    assert ahead == [130, 140, 280, 290]
    assert sum(r["fall_ahead"] is None for r in t["rows"]) == 2
    assert body["skipped"] == [] and body["pooled"]["falls"] == 2
    # the verdict: Holm over the two hypotheses
    assert body["pooled"]["holm"] == {"h1": pytest.approx(min(1.0, 2 * body["pooled"]["h1_p"])), "h2": 1.0}


def test_a_low_own_pairs_value_before_each_fall_is_what_h2_counts(tmp_path):
    returns = [800.0] * 40
    returns[14:] = [200.0] * 26
    returns[29:] = [-300.0] * 11
    own = [0.9] * 40
    own[12] = own[27] = 0.6  # two evaluations before each fall
    folder = write_results(tmp_path / "run", [trial("gail", 0, returns, own), trial("gail", 1, [0.0] * 40, None)])
    body = lead.analyse([str(folder)], "gail", lead.FALL_SHARE, lead.FROM_SHARE)
    # low: the two before the falls and the first two ties; ahead of a fall: 130, 140, 280, 290
    assert body["trials"][0]["h2_table"] == [[2, 2], [2, 23]]
    assert body["trials"][0]["h2_p"] == pytest.approx(
        stats.fisher_exact([[2, 2], [2, 23]], alternative="greater").pvalue
    )
    assert body["skipped"] == ["run/hopper/gail-seed1"]


def test_no_trial_with_the_diagnostic_is_one_error_line_and_exit_2(tmp_path):
    folder = write_results(tmp_path / "run", [trial("gail", 0, [1.0] * 10, None)])
    out = tmp_path / "out.json"
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), str(folder), "--json-out", str(out)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [f"collapse_lead.py: error: no gail trial in {folder} logged {lead.OWN}"]
    assert not out.exists()
