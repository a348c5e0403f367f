"""The sweep statistics against values computed independently of the code under test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from harness.analysis import (
    config_labels,
    holm,
    iqm,
    mean_curves,
    probability_of_improvement,
    reads,
    stratified_bootstrap_ci,
    summarise,
    welch_p_value,
)
from harness.results import TrialRecord

A = [74.1, 80.3, 69.8, 77.5, 72.0]
B = [31.2, 55.0, 12.4, 40.8, 25.1]


def test_welch_matches_the_textbook_formula():
    a, b = np.array(A), np.array(B)
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    t = (a.mean() - b.mean()) / math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    assert welch_p_value(A, B) == pytest.approx(2 * stats.t.sf(abs(t), df), rel=1e-12)
    assert math.isnan(welch_p_value([1.0], B))
    # neither side varies: the statistic is 0 / 0 or infinite, no test (not p = 0)
    assert math.isnan(welch_p_value([1.0, 1.0, 1.0], [0.0, 0.0])) and math.isnan(welch_p_value([2.0, 2.0], [2.0, 2.0]))
    assert np.isfinite(welch_p_value([1.0, 1.0, 1.0], [0.0, 1.0, 0.0]))  # one side varying is a test


def test_holm_on_fixed_p_values():
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04 -> running max
    adj = holm({"a": 0.01, "b": 0.04, "c": 0.03, "d": 0.005})
    assert adj == pytest.approx({"a": 0.03, "b": 0.06, "c": 0.06, "d": 0.02})
    assert holm({"a": 0.6, "b": 0.5}) == pytest.approx({"a": 1.0, "b": 1.0})
    # an untestable comparison stays nan and still counts in the family (as p = 1 would)
    out = holm({"a": float("nan"), "b": 0.02})
    assert math.isnan(out["a"]) and out["b"] == pytest.approx(0.04)
    assert holm({"a": float("nan"), "b": 0.02, "c": 0.01}) == pytest.approx(
        {"a": float("nan"), "b": 0.04, "c": 0.03}, nan_ok=True
    )


def test_iqm_bootstrap_and_probability_of_improvement():
    assert iqm([1, 2, 3, 4, 100, 5, 6, 7]) == pytest.approx(np.mean([3, 4, 5, 6]))
    lo, hi = stratified_bootstrap_ci([A, B])
    pooled = iqm(A + B)
    assert lo < pooled < hi
    lo2, hi2 = stratified_bootstrap_ci([A, B])
    assert (lo, hi) == (lo2, hi2)  # seeded
    assert probability_of_improvement(A, B) == 1.0
    assert probability_of_improvement([1, 2], [2, 3]) == pytest.approx((0 + 0 + 0.5 + 0) / 4)


def test_summary_logs_corrected_p_values_and_iqm():
    outcomes = [TrialRecord("", "ours", i, r) for i, r in enumerate(A)]
    outcomes += [TrialRecord("", "gail", i, r) for i, r in enumerate(B)]
    outcomes += [TrialRecord("", "oracle", i, r + 1.0) for i, r in enumerate(A)]
    metrics, table = summarise(outcomes)
    raw = {m: welch_p_value(A, other) for m, other in (("gail", B), ("oracle", [r + 1 for r in A]))}
    assert metrics["stats/p_value/ours_vs_gail"] == pytest.approx(raw["gail"])
    assert metrics["stats/p_value_holm/ours_vs_gail"] == pytest.approx(holm(raw)["gail"])
    assert metrics["stats/p_value_holm/ours_vs_oracle"] == pytest.approx(holm(raw)["oracle"])
    assert metrics["summary/ours/return_iqm"] == pytest.approx(iqm(A))
    assert metrics["summary/ours/return_iqm_ci_low"] <= iqm(A) <= metrics["summary/ours/return_iqm_ci_high"]
    assert metrics["stats/prob_improvement/ours_vs_gail"] == 1.0
    assert "Holm-corrected" in table and "IQM" in table


def test_summarise_groups_by_setting_and_config_and_corrects_within_each():
    outcomes = []
    for config, shift in (("weights.sigma=1.0", 0.0), ("weights.sigma=5.0", 10.0)):
        outcomes += [TrialRecord("pointmass", "ours", i, r + shift, config=config) for i, r in enumerate(A)]
        outcomes += [TrialRecord("pointmass", "gail", i, r, config=config) for i, r in enumerate(B)]
    metrics, table = summarise(outcomes)
    g1, g5 = "pointmass/weights.sigma:1.0/", "pointmass/weights.sigma:5.0/"
    assert metrics[f"summary/{g1}ours/return_mean"] == pytest.approx(np.mean(A))
    assert metrics[f"summary/{g5}ours/return_mean"] == pytest.approx(np.mean(A) + 10.0)
    assert metrics[f"summary/{g5}gail/return_mean"] == pytest.approx(np.mean(B))
    for g, shift in ((g1, 0.0), (g5, 10.0)):
        expected = stats.ttest_ind(np.add(A, shift), B, equal_var=False).pvalue
        assert metrics[f"stats/p_value/{g}ours_vs_gail"] == pytest.approx(expected)
        assert metrics[f"stats/p_value_holm/{g}ours_vs_gail"] == pytest.approx(expected)  # one comparison each
    assert "summary/ours/return_mean" not in metrics
    assert "pointmass, weights.sigma=1.0:" in table and "pointmass, weights.sigma=5.0:" in table


def test_config_labels_name_only_what_varies():
    configs = [
        {"setting": "pointmass", "method": m, "seed": s, "weights.sigma": sig, "gaifo.steps": 100}
        for m in ("ours", "gail")
        for s in (0, 1)
        for sig in (1.0, 5.0)
    ]
    labels = config_labels(configs)
    assert set(labels) == {"weights.sigma=1.0", "weights.sigma=5.0"}
    assert config_labels([{"method": "ours", "seed": 0}, {"method": "gail", "seed": 1}]) == ["default", "default"]


def test_options_a_method_brings_do_not_split_it_from_the_others():
    # ours-tuned brings its setting's stage-1 options; gail keeps the paper's: one config
    configs = [
        {"method": "ours-tuned", "seed": s, "fmdp.velocities": "ignore", "weights.sigma": "adaptive"} for s in (0, 1)
    ] + [{"method": "gail", "seed": s, "fmdp.velocities": "count", "weights.sigma": 5.0} for s in (0, 1)]
    assert config_labels(configs) == ["default"] * 4
    # what a grid varies within a method still labels the trials
    grid = configs + [{"method": "ours-tuned", "seed": 2, "fmdp.velocities": "count", "weights.sigma": "adaptive"}]
    assert config_labels(grid)[-1] == "fmdp.velocities=count"


def test_what_a_method_cannot_bring_labels_the_trials_even_where_it_varies_only_between_methods():
    # two sweeps pooled: ours on the held-out draw, gail on the first: not one config
    configs = [{"setting": "hopper", "method": "ours", "seed": s, "demo_draw": 1} for s in (0, 1)]
    configs += [{"setting": "hopper", "method": "gail", "seed": s, "demo_draw": 0} for s in (0, 1)]
    assert config_labels(configs) == ["demo_draw=1"] * 2 + ["demo_draw=0"] * 2
    # options of a stage 2 a trial does not run do not count (dcc's trials hold gaifo's budget)
    configs = [{"method": "dcc", "seed": 0, "gaifo.steps": 70_000_000}, {"method": "gail", "seed": 0, "gaifo.steps": 1}]
    assert config_labels(configs) == ["default", "default"]
    # the same whether the values are as a trial dumps them or as MLflow logged them
    logged = [{k: str(v) for k, v in c.items()} for c in configs]
    assert config_labels(logged) == ["default", "default"]
    # a stage 2's budget that both trials read does label them
    both = [{"method": "gail", "seed": 0, "gaifo.steps": 70_000_000}, {"method": "gail", "seed": 1, "gaifo.steps": 1}]
    assert config_labels(both) == ["gaifo.steps=70000000", "gaifo.steps=1"]


def test_a_trial_reads_its_own_stage_2_and_stage_1_only_where_its_method_has_one():
    dumped = {"method": "gail", "imitation": "gaifo", "acquisition": None, "gaifo.steps": 1, "weights.sigma": 5.0}
    assert reads(dumped, "gaifo.steps") and not reads(dumped, "weights.sigma") and not reads(dumped, "sail.steps")
    assert not reads(dumped, "acquisition.budget")
    assert reads({**dumped, "method": "ours"}, "weights.sigma")
    assert reads({"method": "sail", "imitation": "gaifo"}, "sail.steps")  # sail is its own stage 2
    assert reads({"method": "gone", "x.y": 1}, "x.y")  # a method no longer known: everything counts


def test_a_stage_2_labels_the_trials_unless_the_method_that_differs_is_a_stage_2_of_its_own():
    # sail is its own stage 2: beside gail's GAIfO, one config
    own = [{"method": "sail", "seed": 0, "imitation": "sail"}, {"method": "gail", "seed": 0, "imitation": "gaifo"}]
    assert config_labels(own) == ["default", "default"]
    # ours with the goal VAE beside gail with GAIfO: two learners, not one config
    borrowed = [
        {"method": "ours", "seed": 0, "imitation": "goal_vae"},
        {"method": "gail", "seed": 0, "imitation": "gaifo"},
    ]
    assert config_labels(borrowed) == ["imitation=goal_vae", "imitation=gaifo"]


def test_configs_are_labelled_within_their_setting():
    # each setting's own budget is no option of the trials
    configs = [
        {"setting": st, "method": m, "seed": 0, "gaifo.steps": n}
        for st, n in (("pointmass", 150_000), ("hopper", 1_000_000))
        for m in ("ours", "gail")
    ]
    assert config_labels(configs) == ["default"] * 4


def test_mean_curves_average_the_seeds_at_the_steps_all_of_them_reached():
    a = TrialRecord("pointmass", "ours", 0, 3.0, curve=[(0, 1.0), (100, 2.0), (200, 3.0)])
    b = TrialRecord("pointmass", "ours", 1, 5.0, curve=[(0, 3.0), (100, 4.0)])  # stopped early
    g = TrialRecord("pointmass", "gail", 0, 1.0, curve=[(0, 0.5), (100, 1.0)])
    curves = mean_curves([a, b, g])
    assert curves["curve/ours/mean"] == [(0, 2.0), (100, 3.0)]
    sd = math.sqrt(2.0)  # the sample std of (1, 3) and of (2, 4)
    for band, sign in (("lower", -1), ("upper", 1)):
        steps, values = zip(*curves[f"curve/ours/{band}"])
        assert steps == (0, 100) and values == pytest.approx([2.0 + sign * sd, 3.0 + sign * sd])
    assert curves["curve/gail/mean"] == curves["curve/gail/lower"] == [(0, 0.5), (100, 1.0)]
    # seeds evaluated at other steps: each interpolated at every step of either within both's span
    c = TrialRecord("pointmass", "oracle", 0, 2.0, curve=[(0, 0.0), (100, 2.0)])
    d = TrialRecord("pointmass", "oracle", 1, 2.0, curve=[(0, 2.0), (50, 2.0), (120, 2.0)])
    assert mean_curves([c, d])["curve/oracle/mean"] == [(0, 1.0), (50, 1.5), (100, 2.0)]
    other = TrialRecord("hopper", "gail", 0, 9.0, config="weights.sigma=5", curve=[(0, 9.0)])
    assert "curve/hopper/weights.sigma:5/gail/mean" in mean_curves([a, other])


def test_a_sweep_stopped_before_any_trial_finished_summarises_to_nothing():
    assert summarise([]) == ({}, "No trial finished.")
    assert mean_curves([]) == {}


def test_with_one_seed_a_method_the_table_says_there_is_no_p_value():
    outcomes = [TrialRecord("", "ours", 0, 3.0), TrialRecord("", "gail", 0, 2.0), TrialRecord("", "gail", 1, 2.5)]
    metrics, table = summarise(outcomes)
    assert math.isnan(metrics["stats/p_value/ours_vs_gail"])
    assert "ours vs gail: no p-value from 1 and 2 seeds (Welch's test needs 2 seeds a method)" in table
    assert "nan" not in table


def test_the_probability_of_improvement_counts_ties_half_and_is_nan_with_a_nan_run():
    from harness.analysis import probability_of_improvement

    assert probability_of_improvement([1.0, 2.0], [1.0, 0.0]) == 0.875  # (0.5 + 1 + 1 + 1) / 4
    assert np.isnan(probability_of_improvement([float("nan"), 5.0], [0.0]))
