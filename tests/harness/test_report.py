"""The report's pivot table (Table 2's shape: methods by the one swept value) and its comparison
over the budget, on hand-made runs; pooling a sweep with its profile, on real MLflow (sqlite)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient
from scipy import stats

from harness.analysis import budget_comparisons
from harness.errors import UsageError
from harness.report import (
    _labelled,
    block_means_table,
    budget_table,
    build_report,
    partially_logged_sentence,
    pivot_table,
    stats_table,
)
from harness.results import TrialRecord
from tests.conftest import write_results_folder


def run(method: str, seed: int, ret: float, curve: list[tuple[int, float]] | None = None, **params: str) -> TrialRecord:
    config = ",".join(f"{k}={v}" for k, v in sorted(params.items())) or "default"
    return TrialRecord(
        run_id=f"{method}-{seed}-{config}",
        setting="swimmer",
        method=method,
        seed=seed,
        params=dict(params),
        final_return=ret,
        best_return=ret,
        curve=curve or [(0, 0.0), (100, ret)],
        mean_weights={},
        config=config,
    )


def test_one_swept_value_gives_methods_by_value_with_mean_and_std():
    returns = {("ours", "20"): [1.0, 3.0], ("ours", "100"): [10.0, 14.0, 12.0], ("gail", "20"): [5.0]}
    runs = [
        run(method, seed, r, demo_percentage=pct) for (method, pct), rs in returns.items() for seed, r in enumerate(rs)
    ]
    table = pivot_table(runs)
    assert table is not None
    lines = table.splitlines()
    assert lines[0] == "swimmer, final return by demo_percentage:"
    assert lines[2] == "| method | 20 | 100 |"  # numeric order, not "100" before "20"
    rows = {line.split(" | ")[0].strip("| "): line for line in lines[4:] if line.startswith("|")}
    assert rows["gail"] == "| gail | 5.00 | - |"  # one seed: the value, no spread; none: a dash
    ours = rows["ours"].strip("| ").split(" | ")
    assert ours[1] == f"{np.mean([1.0, 3.0]):.2f} +- {np.std([1.0, 3.0], ddof=1):.2f}"
    assert ours[2] == f"{np.mean([10.0, 14.0, 12.0]):.2f} +- {np.std([10.0, 14.0, 12.0], ddof=1):.2f}"


def test_no_pivot_when_nothing_or_more_than_one_thing_varies():
    assert pivot_table([run("ours", 0, 1.0), run("gail", 0, 2.0)]) is None
    two = [run("ours", 0, 1.0, demo_percentage="20", sigma="1"), run("ours", 1, 2.0, demo_percentage="50", sigma="5")]
    assert pivot_table(two) is None
    mixed = [run("ours", 0, 1.0, demo_percentage="20"), run("ours", 1, 2.0, sigma="5")]
    assert pivot_table(mixed) is None


STEPS = list(range(0, 1001, 100))  # evaluations at 0, 100, ..., 1000


def curve_runs(method: str, returns: dict[int, list[float]]) -> list[TrialRecord]:
    """One run per seed; returns[t] holds each seed's evaluation at step t."""
    n = len(next(iter(returns.values())))
    return [run(method, s, returns[STEPS[-1]][s], [(t, returns[t][s]) for t in STEPS]) for s in range(n)]


def test_budget_table_finds_the_first_budget_where_ours_is_ahead_and_how_long_it_holds():
    rng = np.random.default_rng(0)
    noise = {t: list(rng.normal(0, 1, 5)) for t in STEPS}
    gail = curve_runs("gail", noise)
    # equal to gail until 300, then 20 above from 400 on except a dip back to gail's level at 800
    lead = {t: [x + (20.0 if t >= 400 and t != 800 else 0.0) + 0.1 * i for i, x in enumerate(noise[t])] for t in STEPS}
    ours = curve_runs("ours", lead)
    (b,) = budget_comparisons(ours + gail)
    assert list(b.steps) == STEPS[1:]  # step 0 (before any training) is not a budget
    assert b.reference == "ours" and b.baseline == "gail" and b.ref.shape == (5, 10)
    sig = b.significant()
    assert list(sig) == [t >= 400 and t != 800 for t in STEPS[1:]]
    table = budget_table(ours + gail)
    # first at 400, 6 of the 7 evaluations from there; at every later one from 900 (after 800's
    # dip); 10 budgets that both methods' seeds evaluated
    assert "| swimmer | default | gail | 400 | 6 of 7 | 900 | 10 |" in table
    # the evenly spaced rows carry the per-step means and the Welch p of those columns
    row = next(line for line in table.splitlines() if line.startswith("| swimmer | default | gail | 1,000 |"))
    cells = row.strip("| ").split(" | ")
    assert float(cells[4]) == pytest.approx(np.mean(lead[1000]), abs=0.01)
    assert float(cells[6]) == pytest.approx(stats.ttest_ind(lead[1000], noise[1000], equal_var=False).pvalue, rel=1e-2)


def test_budget_table_says_none_when_ours_never_pulls_ahead_and_skips_one_seed_groups():
    rng = np.random.default_rng(1)
    ours = curve_runs("ours", {t: list(rng.normal(0, 1, 5)) for t in STEPS})
    gail = curve_runs("gail", {t: list(rng.normal(0, 1, 5) + 5) for t in STEPS})  # gail ahead throughout
    lone = curve_runs("oracle", {t: [1.0] for t in STEPS})  # one seed: no p-value
    assert "| swimmer | default | gail | none up to 1,000 | - | not at the last | 10 |" in budget_table(
        ours + gail + lone
    )
    assert [b.baseline for b in budget_comparisons(ours + gail + lone)] == ["gail"]


def test_curves_are_compared_step_by_step_only_where_they_count_the_same_steps():
    """DCC's curve counts the gradient steps of its action maps, GAIfO's and SAIL's environment
    steps: a DCC reference is compared with none of them along the curve (only at the end), and
    SAIL with gail is."""
    from dataclasses import replace

    rng = np.random.default_rng(2)

    def of(method: str, imitation: str) -> list[TrialRecord]:
        runs = curve_runs(method, {t: list(rng.normal(0, 1, 3)) for t in STEPS})
        return [replace(r, params={"imitation": imitation}) for r in runs]

    dcc, gail, sail = of("dcc", "dcc"), of("gail", "gaifo"), of("sail", "sail")
    assert budget_comparisons(dcc + gail + sail, "dcc") == []
    assert "whose curves count the same steps" in budget_table(dcc + gail + sail, reference="dcc")
    assert [b.baseline for b in budget_comparisons(dcc + gail + sail, "sail")] == ["gail"]


def test_a_power_check_compares_the_oracle_with_gail_and_ours_takes_precedence():
    """Without ours (a power check: the oracle against uniform weights), the oracle is the method
    under test in the tables, the budget section and the parent run's metrics; with ours, ours is."""
    from harness.analysis import summarise
    from harness.report import stats_table

    oracle = [run("oracle", s, x) for s, x in enumerate([40.0, 44.0, 61.0, 42.0, 44.5])]
    gail = [run("gail", s, x) for s, x in enumerate([19.5, 34.0, 45.7, 30.7, 28.4])]
    p = stats.ttest_ind([r.final_return for r in oracle], [r.final_return for r in gail], equal_var=False).pvalue
    assert f"| swimmer | default | gail | {p:.3g} | {p:.3g} |" in stats_table(oracle + gail)
    metrics, text = summarise(oracle + gail)
    assert metrics["stats/p_value/oracle_vs_gail"] == pytest.approx(p)
    assert "oracle vs gail: Welch p" in text
    assert [b.reference for b in budget_comparisons(oracle + gail)] == ["oracle"]
    ours = [run("ours", s, x) for s, x in enumerate([41.0, 45.0, 60.0, 43.0, 44.0])]
    metrics, _ = summarise(ours + oracle + gail)
    assert {"stats/p_value/ours_vs_oracle", "stats/p_value/ours_vs_gail"} <= set(metrics)
    assert not any("oracle_vs" in k for k in metrics)
    assert "ours vs |" in stats_table(ours + oracle + gail)


def test_the_returns_table_gives_the_iqm_only_with_ten_seeds_a_method():
    from harness.report import returns_table

    five = [run(m, s, float(s + k)) for k, m in enumerate(("ours", "gail")) for s in range(5)]
    assert "IQM" not in returns_table(five).splitlines()[0]
    assert "IQM and its bootstrap CI are left out under 10 seeds a method." in returns_table(five)
    ten = [run(m, s, float(s + k)) for k, m in enumerate(("ours", "gail")) for s in range(10)]
    head, _, first = returns_table(ten).splitlines()[:3]
    assert "IQM [95% CI]" in head and len(first.split("|")) == len(head.split("|"))


def test_the_returns_table_gives_every_seeds_final_return_in_seed_order():
    from harness.report import returns_table

    runs = [run("gail", 7, 2.5), run("gail", 3, 1.25), run("ours", 3, 4612.4), run("ours", 7, 123.6)]
    table = returns_table(runs).splitlines()
    assert table[0].endswith("| final return per seed |")
    assert table[2].endswith("| 3: 1.25, 7: 2.50 |") and table[3].endswith("| 3: 4612, 7: 124 |"), table


def test_the_returns_table_gives_each_methods_share_of_the_ceiling_its_sweep_recorded(harness_home):
    """The share of the ceiling (the power check's 70% bar) beside each mean: the ceiling the
    sweep recorded, the first of pooled sweeps that differ (and the sentence says so), the
    imitator's expert as it is now where none was recorded (the point mass: its planner), and a
    setting with neither is named, not silently left out."""
    from algos.experts import imitator_ceiling
    from envs.settings import get_setting
    from harness.report import ceilings_for, returns_table

    runs = [run(m, s, x) for m, xs in (("oracle", [30.0, 50.0]), ("gail", [10.0, 20.0])) for s, x in enumerate(xs)]
    values, sentence = ceilings_for(["swimmer"], [{"swimmer": 50.0}, {"swimmer": 40.0}])
    assert values == {"swimmer": 50.0}
    assert "swimmer 50.00 (recorded by its sweep, the pooled sweeps also recorded 40.00)" in sentence
    table = returns_table(runs, values).splitlines()
    assert "share of the ceiling" in table[0] and len(table[2].split("|")) == len(table[0].split("|"))
    rows = {line.split(" | ")[2]: line for line in table[2:4]}
    assert " 80% |" in rows["oracle"] and " 30% |" in rows["gail"]  # 40 / 50 and 15 / 50
    assert "share of the ceiling" not in returns_table(runs).splitlines()[0]
    # nothing recorded, and this home has no experts: the point mass's planner, Swimmer's none
    values, sentence = ceilings_for(["pointmass", "swimmer"], [])
    assert values == {"pointmass": imitator_ceiling(get_setting("pointmass"))}
    assert (
        f"pointmass {values['pointmass']:.2f} (the imitator's expert as it is now: the sweep recorded none)" in sentence
    )
    assert sentence.endswith(
        "No ceiling for swimmer: the experts folder holds no imitator's expert for it (HARNESS_HOME moves that folder too)."
    )


def test_an_imitator_expert_trained_since_the_sweep_raises_its_recorded_ceiling(harness_home):
    """The ceiling is the best return the imitator is known to reach: where its committed expert
    now beats what the sweep recorded, the expert's return replaces it and the sentence says so;
    a lower expert leaves the recorded one."""
    from harness.report import ceilings_for

    folder = harness_home / "experts" / "Swimmer-rot3_10"
    folder.mkdir(parents=True)
    (folder / "meta.json").write_text(json.dumps({"return_mean": 120.0}))
    values, sentence = ceilings_for(["swimmer"], [{"swimmer": 58.27}])
    assert values == {"swimmer": 120.0}
    assert "swimmer 120.00 (the imitator's expert now, above the 58.27 its sweep recorded)" in sentence
    (folder / "meta.json").write_text(json.dumps({"return_mean": 50.0}))
    values, sentence = ceilings_for(["swimmer"], [{"swimmer": 58.27}])
    assert values == {"swimmer": 58.27} and "swimmer 58.27 (recorded by its sweep)" in sentence


def test_a_results_file_keeps_the_ceilings_and_an_older_one_gives_them_from_its_table(harness_home):
    from harness.results import ceiling_sentence, load_results, write_sweep_results

    trial = {"setting": "swimmer", "method": "oracle", "seed": 0}
    final = {"eval/final_return": 40.0, "eval/best_return": 45.0, "env_steps": 100, "weights_json": "{}"}
    file = write_sweep_results("toy", "a toy", [(trial, final)], "the table", {"git_commit": "abc"}, {"swimmer": 58.27})
    header, records = load_results(file)
    assert header["ceilings"] == {"swimmer": 58.27} and records[0].final_return == 40.0
    body = json.loads(file.read_text())
    del body["ceilings"]  # as a file written before the field existed
    body["table"] = f"| oracle | 40 |\n\n{ceiling_sentence('swimmer', 58.27)}\n\n{ceiling_sentence('hopper', 3515.78)}"
    file.write_text(json.dumps(body))
    assert load_results(file)[0]["ceilings"] == {"swimmer": 58.27, "hopper": 3515.78}
    assert "| swimmer | default | oracle | 1 | 40.00 (one seed) | 69% |" in build_report(str(file)).markdown


def test_a_report_read_for_its_tables_opens_no_figure_and_one_without_curves_draws_them_quietly(harness_home):
    import warnings

    import matplotlib.pyplot as plt

    from harness.report import write_report
    from harness.results import write_sweep_results

    trial = {"setting": "swimmer", "method": "oracle", "seed": 0}
    final = {"eval/final_return": 40.0, "eval/best_return": 45.0, "env_steps": 100, "weights_json": "{}"}
    file = write_sweep_results("toy", "a toy", [(trial, final)], "", {"git_commit": "abc"}, {"swimmer": 58.27})
    before = plt.get_fignums()
    report = build_report(str(file))
    assert plt.get_fignums() == before  # the figures are drawn when written, not when built
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "no artists with labels" for a trial without a curve
        written = write_report(report, harness_home / "out")
    assert {p.name for p in written} == {"report.md", *report.figures}
    assert plt.get_fignums() == before  # each closed once saved
    assert plt.imread(harness_home / "out" / "learning_curves.png").ndim == 3


def test_the_budget_section_says_where_a_decaying_step_size_makes_the_curve_no_shorter_budget(harness_home):
    from harness.results import write_sweep_results

    final = {"eval/final_return": 40.0, "eval/best_return": 45.0, "env_steps": 100, "weights_json": "{}"}
    for name, gaifo in (("constant", {}), ("decaying", {"step_decay": 0.5})):
        trials = [({"setting": "swimmer", "method": m, "seed": 0, "gaifo": gaifo}, final) for m in ("oracle", "gail")]
        file = write_sweep_results(name, "a toy", trials, "", {"git_commit": "abc"}, {"swimmer": 58.27})
        said = "only the last step is a budget a trial ends on" in build_report(str(file)).markdown
        assert said == (name == "decaying"), name


def test_a_results_file_written_before_its_sweep_ended_is_reported_as_such(harness_home):
    from harness.results import load_results, unfinished_entries, write_sweep_results

    trial = {"setting": "swimmer", "method": "oracle", "seed": 0}
    final = {"eval/final_return": 40.0, "eval/best_return": 45.0, "env_steps": 100, "weights_json": "{}"}
    file = write_sweep_results(
        "toy", "a toy", [(trial, final)], "", {"git_commit": "abc"}, {"swimmer": 58.27}, False, "r1"
    )
    assert load_results(file)[0]["complete"] is False
    assert [t["trial"] for t in unfinished_entries("toy", "r1")] == [trial]  # what its resumed sweep starts from
    assert unfinished_entries("other", "r1") == [] and unfinished_entries("toy", "r2") == []  # a new sweep's: none
    md = build_report(str(file)).markdown
    assert f"The sweep has not finished (`{file}` was written before its sweep ended)" in md
    assert "| swimmer | default | oracle | 1 | 40.00 (one seed) | 69% |" in md  # its trials, reported

    write_sweep_results("toy", "a toy", [(trial, final)], "the table", {"git_commit": "abc"}, {"swimmer": 58.27})
    assert load_results(file)[0]["complete"] is True and unfinished_entries("toy", "r1") == []
    assert "has not finished" not in build_report(str(file)).markdown
    body = json.loads(file.read_text())
    del body["complete"]  # as a file written before the field existed: at its sweep's end
    file.write_text(json.dumps(body))
    assert load_results(file)[0]["complete"] is True


def test_block_means_average_each_run_over_its_block_then_the_seeds():
    # two seeds evaluated every 100 steps up to 1,000; five blocks of 200 steps
    a = run("gail", 0, 0.0, [(0, 0.0)] + [(t, float(t)) for t in range(100, 1001, 100)])
    b = run("gail", 1, 0.0, [(0, 0.0)] + [(t, float(-t)) for t in range(100, 1001, 100)] + [(1100, 5.0)])
    c = run("ours", 0, 0.0, [(0, 9.0), (500, 2.0), (1000, 4.0)])
    table = block_means_table([a, b, c])
    # gail: block (0, 200] is seed 0's mean 150 and seed 1's -150, so 0; every block 0; seed 1's
    # evaluation past the shortest curve's end (1,000) is left out
    assert "| swimmer | default | gail | 2 | 5 x 200 environment steps | 0.00 / 0.00 / 0.00 / 0.00 / 0.00 |" in table
    # ours: step 0 (before training) is in no block; blocks without an evaluation print '-'
    assert "| swimmer | default | ours | 1 | 5 x 200 environment steps | - / - / 2.00 / - / 4.00 |" in table
    # digits by the row's size: whole numbers from 100 up, one decimal from 10, else two
    a_only = block_means_table([a])
    assert "| 1 | 5 x 200 environment steps | 150 / 350 / 550 / 750 / 950 |" in a_only
    d = run("gail", 0, 0.0, [(0, 0.0)] + [(t, 12.34) for t in range(100, 1001, 100)])
    assert "| 1 | 5 x 200 environment steps | 12.3 / 12.3 / 12.3 / 12.3 / 12.3 |" in block_means_table([d])


def _log_sweep(
    client: MlflowClient,
    experiment: str,
    returns: dict[str, list[float]],
    extra: dict[str, str] | None = None,
    finished: bool = True,
) -> str:
    """An experiment as a sweep leaves it: an analysis parent run (still running where not
    ``finished``) and one finished run per trial; the parent's id."""
    exp = client.create_experiment(experiment)
    parent = client.create_run(exp, tags={"role": "analysis"}, run_name=f"{experiment}-analysis")
    for method, xs in returns.items():
        for seed, x in enumerate(xs):
            r = client.create_run(exp, tags={"mlflow.parentRunId": parent.info.run_id})
            params = {"setting": "swimmer", "method": method, "seed": str(seed), "gaifo.steps": "100", **(extra or {})}
            for k, v in params.items():
                client.log_param(r.info.run_id, k, v)
            client.log_metric(r.info.run_id, "eval/return", 0.0, step=0)
            client.log_metric(r.info.run_id, "eval/return", x, step=100)
            client.log_metric(r.info.run_id, "eval/final_return", x)
            client.set_terminated(r.info.run_id)
    if finished:
        client.set_terminated(parent.info.run_id)
    return str(parent.info.run_id)


def test_report_pools_a_sweep_with_its_profile(harness_home):
    from harness import paths

    client = MlflowClient(paths.tracking_uri())
    main_returns = {"ours": [10.0, 12.0, 11.0], "gail": [1.0, 3.0, 2.0]}
    oracle_returns = {"oracle": [9.0, 14.0, 12.0]}
    _log_sweep(client, "toy-methods", main_returns)
    # the profile ran on a later version that logs one more option (the main sweep's runs predate it)
    _log_sweep(client, "toy-methods-oracle", oracle_returns, extra={"fmdp.velocities": "count"})
    report = build_report(["toy-methods", "toy-methods-oracle"])
    assert len(report.runs) == 9
    assert {r.config for r in report.runs} == {"default"}  # one group per method, not split by the new option
    assert "to group them: fmdp.velocities." in report.markdown
    assert report.experiment == "toy-methods + toy-methods-oracle"
    ours = main_returns["ours"]
    for method, x in {**main_returns, **oracle_returns}.items():
        assert f"| swimmer | default | {method} | 3 | {np.mean(x):.2f} +- {np.std(x, ddof=1):.2f} |" in report.markdown
    for method, x in (("gail", main_returns["gail"]), ("oracle", oracle_returns["oracle"])):
        p = stats.ttest_ind(ours, x, equal_var=False).pvalue
        assert f"| swimmer | default | {method} | {p:.3g} |" in report.markdown  # Welch, raw column
    # alone, the main sweep has no oracle; two values of a param all runs logged do split the groups
    assert "| oracle |" not in build_report("toy-methods").markdown
    _log_sweep(client, "toy-sigma", {"ours": [1.0, 2.0]}, extra={"weights.sigma": "5"})
    _log_sweep(client, "toy-sigma-adaptive", {"ours": [3.0, 4.0]}, extra={"weights.sigma": "adaptive"})
    split = build_report(["toy-sigma", "toy-sigma-adaptive"])
    assert {r.config for r in split.runs} == {"weights.sigma=5", "weights.sigma=adaptive"}
    with pytest.raises(UsageError, match="--run-id"):
        build_report(["toy-methods", "toy-methods-oracle"], parent_run_id="x")


def test_a_running_sweeps_report_says_so_and_stays_out_of_its_analysis_run(harness_home, capsys):
    """A report of a sweep still in progress covers the trials finished so far, says so, and is
    not logged under the analysis run (where it would stay, unmarked, beside the finished sweep);
    once the sweep has finished, it is."""
    from harness import paths
    from harness.cli import main

    client = MlflowClient(paths.tracking_uri())
    parent = _log_sweep(client, "toy-running", {"ours": [10.0, 12.0], "gail": [1.0, 3.0]}, finished=False)
    assert main(["report", "toy-running", "--out", str(harness_home / "r")]) == 0
    out = capsys.readouterr().out
    assert "The sweep has not finished (toy-running's analysis run is RUNNING)" in out
    assert "not logged in MLflow, its sweep has not finished" in out
    assert (harness_home / "r" / "report.md").exists()
    assert client.list_artifacts(parent) == []
    client.set_terminated(parent)
    assert main(["report", "toy-running", "--out", str(harness_home / "r")]) == 0
    out = capsys.readouterr().out
    assert "has not finished" not in out and f"also in MLflow run {parent} under report/" in out
    assert [a.path for a in client.list_artifacts(parent)] == ["report"]


def test_a_missing_or_foreign_results_file_is_one_usage_error(tmp_path):
    with pytest.raises(UsageError, match="no results file"):
        build_report(str(tmp_path / "missing"))
    (tmp_path / "trials.json").write_text('{"experiment": "x"}')
    with pytest.raises(UsageError, match="not a results file"):
        build_report(str(tmp_path))
    with pytest.raises(UsageError, match="not both"):
        build_report([str(tmp_path), "toy-methods"])


def test_the_success_table_compares_the_success_rates_where_the_imitator_defines_success():
    from dataclasses import replace

    from harness.report import success_table

    rates = {"ours": [1.0, 0.9, 1.0, 0.8], "gail": [0.2, 0.0, 0.4, 0.1]}
    runs = [replace(run(m, i, 0.0), final_success=x) for m, xs in rates.items() for i, x in enumerate(xs)]
    table = success_table(runs)
    p = stats.ttest_ind(rates["ours"], rates["gail"], equal_var=False).pvalue
    assert f"| gail | 4 | 0.18 +- 0.17 | {p:.3g} ({p:.3g}) |" in table, table
    assert "| ours | 4 | 0.93 +- 0.10 | - |" in table
    assert success_table([run("ours", 0, 1.0)]) is None  # the point mass defines no success


def test_report_json_gives_the_trials_the_summary_and_the_files(harness_home, capsys):
    """``harness report RESULTS --json`` on a committed results file: the trials as the tables
    count them, the analysis's metrics, the ceilings, the files written."""
    import json

    from harness.cli import main

    committed = Path(__file__).resolve().parents[2] / "results" / "pointmass-power"
    assert main(["report", str(committed), "--out", str(harness_home / "r"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["trials"]) == 30 and {t["method"] for t in out["trials"]} == {"ours", "gail", "oracle"}
    ours = [t["final_return"] for t in out["trials"] if t["method"] == "ours"]
    assert out["summary"]["summary/ours/return_mean"] == pytest.approx(np.mean(ours))
    recorded = json.loads((committed / "trials.json").read_text())["ceilings"]  # what its sweep recorded
    assert out["ceilings"] == recorded and recorded["pointmass"] == pytest.approx(4.25, abs=0.005)
    assert str(harness_home / "r" / "report.md") in out["written"]


def test_experts_list_json_matches_the_committed_experts(capsys):
    import json

    from harness.cli import main

    assert main(["experts", "list", "hopper", "--json"]) == 0
    rows = {r["variant"]: r for r in json.loads(capsys.readouterr().out)}
    experts = Path(__file__).resolve().parents[2] / "experts"
    for name, row in rows.items():
        meta = json.loads((experts / name / "meta.json").read_text())
        assert (row["steps"], row["return_mean"]) == (meta["steps"], meta["return_mean"])
    assert rows["Hopper-gravity12"]["roles"] == ["hopper imitator"]


def test_runs_log_only_their_methods_params_and_the_report_still_groups_by_the_swept_option(harness_home):
    """A grid of ours and gail over weights.sigma: gail's runs do not log weights.* (gail reads
    no stage-1 option), yet the report puts each gail run into its sigma's group, from the whole
    config each run carries as a tag."""
    from types import SimpleNamespace

    from harness.analysis import config_labels
    from harness.config import flatten, make_trial_config
    from harness.tracking import MlflowTrialLogger, ensure_experiment
    from harness.trial import trial_key

    trials = [
        make_trial_config({"setting": "pointmass", "method": m, "seed": s, "weights": {"sigma": sigma}})
        for m in ("ours", "gail")
        for sigma in (1.0, 5.0)
        for s in (0, 1)
    ]
    dumps = [t.model_dump(mode="json") for t in trials]
    labels = {trial_key(d): lab for d, lab in zip(dumps, config_labels([flatten(d) for d in dumps]))}
    experiment = ensure_experiment("per-method")
    logger = MlflowTrialLogger(experiment, None, labels)
    parent = logger.client.create_run(experiment, tags={"role": "analysis"})
    logger.parent_run_id = parent.info.run_id
    for i, (cfg, dump) in enumerate(zip(trials, dumps)):
        trial = SimpleNamespace(trial_id=f"t{i}", config={"trial": dump})
        logger.on_trial_start(0, [], trial)
        ret = (10.0 if cfg.method == "ours" else 2.0) + cfg.weights.sigma + cfg.seed  # type: ignore[operator]
        logger.on_trial_result(0, [], trial, {"eval/return": ret, "eval/final_return": ret, "env_steps": 100})
        logger.on_trial_complete(0, [], trial)
        params = logger.client.get_run(logger.run_ids[trial.trial_id]).data.params
        assert ("weights.sigma" in params) == (cfg.method == "ours") and "gaifo.steps" in params
        if cfg.method == "gail":
            assert not any(
                k.startswith(("fmdp.", "weights.", "id_feas.", "sail.", "dcc.", "goal_vae.")) for k in params
            )
    report = build_report("per-method")
    assert {(r.method, r.config) for r in report.runs} == {
        (m, f"weights.sigma={s}") for m in ("ours", "gail") for s in (1.0, 5.0)
    }
    assert "| pointmass | weights.sigma=1.0 | gail | 2 | 3.50 +- 0.71 |" in report.markdown
    assert "| pointmass | weights.sigma=5.0 | ours | 2 | 15.50 +- 0.71 |" in report.markdown


def test_a_moved_store_finds_its_artifacts(tmp_path, monkeypatch, capsys):
    """MLflow records artifact locations as absolute paths; after the harness home (store and
    artifacts together) moves, the harness's client points them at the store's new place, once."""
    import shutil

    from harness import tracking
    from tests.conftest import point_home_at

    point_home_at(tmp_path / "before", monkeypatch)
    experiment = tracking.ensure_experiment("moved")
    c = tracking.client()
    run = c.create_run(experiment)
    (tmp_path / "weights.json").write_text('{"rotated": 0.6}')
    c.log_artifact(run.info.run_id, str(tmp_path / "weights.json"), "feasibility")
    c.set_terminated(run.info.run_id)

    shutil.move(tmp_path / "before", tmp_path / "after")
    home = point_home_at(tmp_path / "after", monkeypatch)
    stale = MlflowClient(f"sqlite:///{home / 'mlruns' / 'mlflow.db'}")
    with pytest.raises(MlflowException, match="Failed to download"):  # MLflow alone looks where the store was
        stale.download_artifacts(run.info.run_id, "feasibility/weights.json", str(tmp_path))
    c = tracking.client()
    assert "artifact paths now under" in capsys.readouterr().err
    assert c.get_experiment(experiment).artifact_location == (home / "mlruns" / "artifacts" / "moved").as_uri()
    got = Path(c.download_artifacts(run.info.run_id, "feasibility/weights.json", str(tmp_path)))
    assert got.read_text() == '{"rotated": 0.6}'
    assert tracking.relocate_artifacts() == 0  # nothing left to move


def test_reference_picks_the_method_compared_with_every_other():
    """``harness report --reference oracle`` on a sweep with ours: the oracle's comparisons (the
    power rule's oracle against gail) instead of ours'; a method the trials lack is one error."""
    from harness.report import stats_table

    path = str(Path(__file__).resolve().parents[2] / "results" / "hopper-methods")
    report = build_report(path, reference="oracle")
    finals = {m: [r.final_return for r in report.runs if r.method == m] for m in ("oracle", "gail", "ours")}
    p = stats.ttest_ind(finals["oracle"], finals["gail"], equal_var=False).pvalue
    assert "## oracle against the baselines" in report.markdown
    assert f"| hopper | default | gail | {p:.3g} |" in report.markdown
    assert "| hopper | default | ours |" in stats_table(report.runs, "oracle")
    assert "## ours against the baselines" in build_report(path).markdown  # the default
    with pytest.raises(UsageError, match="--reference sail: the report's trials have no sail runs"):
        build_report(path, reference="sail")


def test_results_of_two_builds_of_the_demonstrations_are_never_one_group(tmp_path):
    """A baseline run on another build of the demonstrations than the grid it is set beside is
    a config of its own, compared with nothing; on the same build it pools with the grid."""

    def folder(name: str, methods: tuple[str, ...], digest: str) -> str:
        trials = [
            {
                "trial": {"setting": "pointmass", "method": m, "seed": s, "gaifo": {"steps": 100}},
                "final_return": float(s + i),
                "best_return": float(s + i),
                "mean_weights": {},
                "curve": [[0, 0.0], [100, float(s + i)]],
            }
            for i, m in enumerate(methods)
            for s in (100, 101, 102)
        ]
        out = write_results_folder(tmp_path / name, trials, {"pointmass": 4.25})
        body = json.loads((out / "trials.json").read_text())
        body["demonstrations"] = {"pointmass": {"rotated": digest, "ghost": "f" * 64}}
        (out / "trials.json").write_text(json.dumps(body))
        return str(out)

    grid = folder("grid", ("gail", "oracle", "ours"), "1" * 64)
    report = build_report([grid, folder("sail-other", ("sail",), "2" * 64)], reference="sail")
    configs = {r.method: r.config for r in report.runs}
    assert configs["sail"].startswith("demonstrations=") and configs["sail"] != configs["gail"]
    assert configs["gail"] == configs["ours"] == configs["oracle"]
    assert "(no comparison: the sweep has no `sail` trials or no baseline)" in report.markdown
    same = build_report([grid, folder("sail-same", ("sail",), "1" * 64)], reference="sail")
    assert {r.config for r in same.runs} == {"default"}
    assert "| pointmass | default | gail |" in stats_table(same.runs, "sail")


def test_a_trial_pooled_twice_is_one_usage_error():
    path = str(Path(__file__).resolve().parents[2] / "results" / "hopper-methods")
    with pytest.raises(UsageError, match=r"are the same trial \(hopper, default, gail, seed 100\)"):
        build_report([path, path])


def test_an_option_older_runs_did_not_log_is_taken_as_its_default_there():
    """Runs from before ``gaifo.step_decay`` existed ran with a constant step (its default, 0):
    pooled with runs that decayed the step, they are another config, not the same one."""

    def gail(seed: int, **params: str) -> TrialRecord:
        return run("gail", seed, 1.0, **{"setting": "swimmer", **params})

    old = [gail(s) for s in (0, 1)]
    new = [gail(s, **{"gaifo.step_decay": "0.5"}) for s in (0, 1)]
    assert {r.config for r in _labelled(old + new)} == {"gaifo.step_decay=0.0", "gaifo.step_decay=0.5"}
    assert "gaifo.step_decay" in partially_logged_sentence(old + new)
    same = [gail(s, **{"gaifo.step_decay": "0.0"}) for s in (2, 3)]
    assert {r.config for r in _labelled(old + same)} == {"default"}


def test_a_baseline_with_one_seed_has_no_p_value_in_the_table():
    from harness.report import stats_table

    runs = [run("ours", 0, 3.0), run("ours", 1, 4.0), run("gail", 0, 2.0)]
    assert "| swimmer | default | gail | none (2 and 1 seeds) | - | 1.00 |" in stats_table(runs)
    # the same value in every seed of both: no p; the probability of improvement is a tie's
    level = [run("ours", 0, 3.0), run("ours", 1, 3.0), run("gail", 0, 3.0), run("gail", 1, 3.0)]
    assert "| gail | none (no spread to test: every seed of each ends at the same value) | - | 0.50 |" in stats_table(
        level
    )
    # each at its own one value (all-or-none success, say): no test either, not p = 0, and the
    # probability of improvement says every seed of one is above every seed of the other
    apart = [run("ours", 0, 1.0), run("ours", 1, 1.0), run("gail", 0, 0.0), run("gail", 1, 0.0)]
    assert "| gail | none (no spread to test: every seed of each ends at 1.00 against 0.00) | - | 1.00 |" in (
        stats_table(apart)
    )


def test_options_older_runs_lacked_are_named_by_section_where_they_lacked_the_whole_section():
    old = [run("gail", s, 1.0, **{"gaifo.steps": "100"}) for s in (0, 1)]
    new = [
        run("sail", s, 2.0, **{"gaifo.steps": "100", "gaifo.step_decay": "0", "sail.lr": "1e-4", "sail.epochs": "5"})
        for s in (0, 1)
    ]
    sentence = partially_logged_sentence(old + new)
    assert "sail (all 2 fields)" in sentence and "gaifo.step_decay" in sentence
    assert "sail.lr" not in sentence and "gaifo.steps" not in sentence
    assert partially_logged_sentence(new) == ""
