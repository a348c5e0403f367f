"""benchmarks/dcc_translation.py on the committed DCC results: step 0 is the untranslated
policy, the best translated epoch is the best point after it, and a file without DCC trials is
refused."""

from __future__ import annotations

import pytest

from harness import paths
from harness.errors import UsageError
from harness.results import load_results
from tests.conftest import benchmark_module


def test_the_translation_table_reads_step_0_apart_from_the_translated_epochs():
    script = benchmark_module("dcc_translation")
    records = load_results(paths.CHECKOUT / "results" / "table3-swimmer-dcc-rebuilt")[1]
    found = script.rows(records)
    assert [r["seed"] for r in found] == [0, 1, 2, 3, 4]
    for r, rec in zip(found, sorted(records, key=lambda x: x.seed), strict=True):
        assert r["untranslated"] == rec.curve[0][1] and r["final"] == rec.curve[-1][1]
        assert r["best_translated"] == max(v for t, v in rec.curve if t > 0)
        assert r["best_translated"] <= rec.best_return  # the overall best may be step 0
    assert "| DCC, final | 12.3 / 10.7 / 26.4 / 11.7 / 11.2 | 14.5 +- 6.7 |" in script.table(found)
    gail = load_results(paths.CHECKOUT / "results" / "power-check-swimmer-paper-rebuilt")[1]
    assert script.rows(gail) == []


def test_a_dcc_trial_without_a_curve_from_step_0_is_refused():
    from dataclasses import replace

    script = benchmark_module("dcc_translation")
    (first, *_) = load_results(paths.CHECKOUT / "results" / "table3-swimmer-dcc-rebuilt")[1]
    with pytest.raises(UsageError, match="no curve from step 0"):
        script.rows([replace(first, curve=first.curve[1:])])
