"""benchmarks/power_check.py: the power check's rule on results files whose outcome is known, and
its table from the committed results files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from scipy import stats

from harness import paths
from harness.errors import UsageError
from tests.conftest import benchmark_module, point_home_at, write_results_folder

SCRIPT = paths.CHECKOUT / "benchmarks" / "power_check.py"
check = benchmark_module("power_check")

CEILING = 1000.0


def write_results(folder, trials, steps=1_000_000):
    entries = [
        {
            "trial": {"setting": setting, "method": method, "seed": seed, "gaifo": {"steps": steps}},
            "final_return": ret,
            "best_return": ret,
            "mean_weights": {},
            "curve": [[0, 0.0], [steps, ret]],
        }
        for setting, method, seed, ret in trials
    ]
    return str(write_results_folder(folder, entries, {s: CEILING for s in check.SETTINGS}))


def pair(setting, oracle, gail, seeds=range(5)):
    return [(setting, "oracle", s, o) for s, o in zip(seeds, oracle)] + [
        (setting, "gail", s, g) for s, g in zip(seeds, gail)
    ]


HIGH = [800.0, 820.0, 760.0, 790.0, 810.0]  # 79.6% of the ceiling
LOW = [300.0, 420.0, 260.0, 350.0, 310.0]


@pytest.fixture
def no_experts(tmp_path, monkeypatch):
    """A harness home without experts: the ceilings are the results files' alone."""
    return point_home_at(tmp_path / "home", monkeypatch)


def run(tmp_path, rows, seeds=(0, 1, 2, 3, 4)):
    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump({"seeds": list(seeds), "rows": rows}))
    return check.analyse(check.load_plan(plan), tmp_path)


def test_three_settings_at_the_share_and_two_above_gail_pass(tmp_path, no_experts):
    folder = write_results(
        tmp_path / "a",
        pair("hopper", HIGH, LOW)  # both bars
        + pair("swimmer", HIGH, LOW)  # both bars
        + pair("walker2d-first", HIGH, HIGH[::-1])  # 70% only: level with gail
        + pair("halfcheetah-first", LOW, LOW),  # neither
    )
    (row,) = run(tmp_path, [{"backbone": "b", "folders": [folder]}])["rows"]
    hopper = row["cells"]["hopper"]
    assert hopper["complete"] and hopper["meets_share"] and hopper["meets_p"]
    assert hopper["oracle_share"] == pytest.approx(sum(HIGH) / 5 / CEILING)
    assert hopper["p"] == pytest.approx(stats.ttest_ind(HIGH, LOW, equal_var=False).pvalue)
    assert row["cells"]["walker2d-first"]["meets_share"] and not row["cells"]["walker2d-first"]["meets_p"]
    assert row["verdict"].startswith("passes: 70% on 3, p < 0.05 on 2")
    assert "ceiling)" not in check.table({"seeds": [0, 1, 2, 3, 4], "rows": [row]})  # no trial above it

    # a trial that ends above the ceiling (gail's seed 4 here): the cell says so, the rule stays
    above = write_results(tmp_path / "above", pair("hopper", HIGH, LOW[:4] + [1200.0]))
    (row,) = run(tmp_path, [{"backbone": "b", "folders": [above]}])["rows"]
    assert row["cells"]["hopper"]["best_final_share"] == pytest.approx(1.2) and row["cells"]["hopper"]["meets_share"]
    assert "(a trial ends at 120% of the ceiling)" in check.table({"seeds": [0, 1, 2, 3, 4], "rows": [row]})


def test_complete_cells_that_cannot_reach_the_bars_fail_and_open_ones_leave_it_undecided(tmp_path, no_experts):
    low = write_results(tmp_path / "low", pair("hopper", LOW, LOW) + pair("swimmer", LOW, LOW))
    (row,) = run(tmp_path, [{"backbone": "b", "folders": [low]}])["rows"]
    assert row["verdict"].startswith("fails: 70% on 0")  # two open cells cannot make 3 at 70%

    # one setting with 2 of 5 oracle seeds: what the other three must reach, on average, for 70%
    partial = write_results(
        tmp_path / "partial",
        pair("hopper", HIGH, LOW) + pair("swimmer", HIGH, LOW) + pair("walker2d-first", [500.0, 600.0], [400.0]),
    )
    (row,) = run(tmp_path, [{"backbone": "b", "folders": [partial]}])["rows"]
    walker = row["cells"]["walker2d-first"]
    assert walker["status"] == "partial" and not walker["complete"]
    assert walker["missing_oracle_need_share"] == pytest.approx((0.7 * CEILING * 5 - 1100.0) / 3 / CEILING)
    assert row["verdict"].startswith("undecided: 70% on 2, p < 0.05 on 2 of 2 complete, 2 open")
    assert "(2 oracle, 1 gail of 5 seeds; the rest need 80% for 70%)" in check.table(
        {"seeds": [0, 1, 2, 3, 4], "rows": [row]}
    )


def test_seeds_outside_the_plan_are_left_out_and_folders_pool(tmp_path, no_experts):
    a = write_results(tmp_path / "a", pair("hopper", HIGH[:3], LOW[:3], seeds=range(3)))
    b = write_results(
        tmp_path / "b", pair("hopper", HIGH[3:], LOW[3:], seeds=range(3, 5)) + pair("hopper", [0.0], [999.0], seeds=[7])
    )
    (row,) = run(tmp_path, [{"backbone": "b", "folders": [a, b]}])["rows"]
    assert row["cells"]["hopper"]["complete"] and row["cells"]["hopper"]["oracle"] == {
        str(s): v for s, v in enumerate(HIGH)
    }


def test_an_expert_trained_since_the_sweeps_raises_the_ceiling_and_the_table_says_so(tmp_path, no_experts):
    """A ceiling recorded by the results files (1000) that the imitator's committed expert now
    beats (1250): the shares are of 1250, so HIGH (79.6% of 1000) no longer meets the 70% bar; a
    lower expert (900) leaves the recorded ceiling."""
    import json

    for variant, ret in (("Hopper-gravity12", 1250.0), ("Swimmer-rot3_10", 900.0)):
        (no_experts / "experts" / variant).mkdir(parents=True)
        (no_experts / "experts" / variant / "meta.json").write_text(json.dumps({"return_mean": ret}))
    folder = write_results(tmp_path / "a", pair("hopper", HIGH, LOW) + pair("swimmer", HIGH, LOW))
    body = run(tmp_path, [{"backbone": "b", "folders": [folder]}])
    hopper, swimmer = body["rows"][0]["cells"]["hopper"], body["rows"][0]["cells"]["swimmer"]
    assert hopper["ceiling"] == 1250.0 and hopper["recorded_ceiling"] == CEILING
    assert hopper["oracle_share"] == pytest.approx(sum(HIGH) / 5 / 1250.0) and not hopper["meets_share"]
    assert swimmer["ceiling"] == CEILING and swimmer["meets_share"]
    line = check.table(body).splitlines()[-1]
    assert "Hopper 1250 (the imitator's expert now; the results files recorded 1000), Swimmer 1000." in line


def test_the_figure_draws_every_seed_of_each_cell_as_a_share_of_the_ceiling(tmp_path, no_experts):
    import numpy as np

    from harness.plots import close, power_check_figure

    folder = write_results(tmp_path / "a", pair("hopper", HIGH, LOW) + pair("swimmer", HIGH[:2], LOW[:1], seeds=[0, 1]))
    body = run(tmp_path, [{"backbone": "`b` at 1e6", "label": "b, 1e6", "folders": [folder]}])
    fig = power_check_figure(body, check.NAMES)
    try:
        axes = fig.axes
        assert [ax.get_title().split(" (")[0] for ax in axes] == list(check.NAMES.values())
        assert [t.get_text() for t in axes[0].get_xticklabels()] == ["b, 1e6"]

        def seeds(ax):  # the scatter points of a panel: (oracle's, gail's) shares in %
            points = [c.get_offsets()[:, 1] for c in ax.collections]
            return [sorted(np.round(y, 6)) for y in points]

        assert seeds(axes[0]) == [
            sorted(np.round([h / CEILING * 100 for h in HIGH], 6)),
            sorted(np.round([x / CEILING * 100 for x in LOW], 6)),
        ]
        assert seeds(axes[1]) == [sorted(np.round([h / CEILING * 100 for h in HIGH[:2]], 6)), [LOW[0] / CEILING * 100]]
        assert seeds(axes[2]) == [] and any(t.get_text() == "not run" for t in axes[2].texts)
        assert any(t.get_text() == f"p\n{body['rows'][0]['cells']['hopper']['p']:.2g}" for t in axes[0].texts)
        assert any(line.get_ydata()[0] == 70.0 for line in axes[0].lines)  # the bar
    finally:
        close(fig)
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--plan", str(tmp_path / "plan.yaml"), "--plot", str(tmp_path / "check.png")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    import matplotlib.pyplot as plt

    assert plt.imread(tmp_path / "check.png").shape[1] > 500


def test_bad_plans_and_a_trial_in_two_files_are_one_line_and_exit_2(tmp_path):
    a = write_results(tmp_path / "a", pair("hopper", HIGH, LOW))
    for plan, says in (
        ({"rows": []}, "needs a list of rows"),
        ({"rows": [{"folders": [a]}]}, "needs a backbone"),
        ({"rows": [{"backbone": "b", "folders": [a, a]}]}, "is in two results files"),
        ({"rows": [{"backbone": "b", "folders": [str(tmp_path / "none")]}]}, "no results file"),
        ({"rows": [{"backbone": "b", "folders": [a], "no_results_file": {"hopper": "x"}}]}, "not an empty cell"),
        ({"rows": [{"backbone": "b", "label": 3, "folders": [a]}]}, "label must be text"),
    ):
        file = tmp_path / "plan.yaml"
        file.write_text(yaml.safe_dump(plan))
        out = tmp_path / "out.json"
        proc = subprocess.run(
            [sys.executable, str(SCRIPT), "--plan", str(file), "--json-out", str(out)], capture_output=True, text=True
        )
        assert proc.returncode == 2 and says in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert not out.exists()


def test_a_cell_whose_trials_ran_on_two_builds_of_the_demonstrations_is_refused(tmp_path, no_experts):
    import json

    folders = []
    for name, method, values, digest in (("a", "oracle", HIGH, "1" * 64), ("b", "gail", LOW, "2" * 64)):
        folder = Path(write_results(tmp_path / name, [("hopper", method, s, x) for s, x in enumerate(values)]))
        body = json.loads((folder / "trials.json").read_text())
        body["demonstrations"] = {"hopper": {"gravity9.8": digest}}
        (folder / "trials.json").write_text(json.dumps(body))
        folders.append(str(folder))
    with pytest.raises(UsageError, match="hopper's trials ran on other demonstrations"):
        run(tmp_path, [{"backbone": "b", "folders": folders}])


def test_a_row_takes_only_trials_of_its_backbone_and_counts_the_steps_they_ran(tmp_path, no_experts):
    import json

    folder = Path(write_results(tmp_path / "r", pair("hopper", HIGH, LOW)))
    body = json.loads((folder / "trials.json").read_text())
    for entry in body["trials"]:
        entry["trial"]["gaifo"]["generator"] = "ppo"
    body["trials"][0]["curve"][-1][0] = 1_003_520  # the last rollout ran past the budget
    (folder / "trials.json").write_text(json.dumps(body))
    with pytest.raises(UsageError, match="hopper oracle seed 0 ran gaifo.generator ppo, not sac"):
        run(tmp_path, [{"backbone": "b", "folders": [str(folder)], "trials": {"gaifo.generator": "sac"}}])
    (row,) = run(tmp_path, [{"backbone": "b", "folders": [str(folder)], "trials": {"gaifo.generator": "ppo"}}])["rows"]
    assert row["cells"]["hopper"]["steps"] == [1_000_000, 1_003_520]
    assert row["verdict"] == "not the check: a trial ran more than 1e6 steps"
    assert "at 1e6/1,003,520" in check.cell_text(row["cells"]["hopper"], 5)


def test_a_row_whose_folders_record_two_ceilings_is_refused(tmp_path, no_experts):
    import json

    a = Path(write_results(tmp_path / "a", [("hopper", "oracle", s, x) for s, x in enumerate(HIGH)]))
    b = Path(write_results(tmp_path / "b", [("hopper", "gail", s, x) for s, x in enumerate(LOW)]))
    body = json.loads((b / "trials.json").read_text())
    body["ceilings"]["hopper"] = CEILING * 2
    (b / "trials.json").write_text(json.dumps(body))
    with pytest.raises(UsageError, match="records hopper's ceiling as 2000.0, another of its folders as 1000.0"):
        run(tmp_path, [{"backbone": "b", "folders": [str(a), str(b)]}])


def test_the_committed_plan_reads_the_committed_results():
    body = check.analyse(check.load_plan(check.PLAN), paths.CHECKOUT)
    rows = {r["backbone"]: r for r in body["rows"]}
    sac = next(r for name, r in rows.items() if name.startswith("`sac`, 4e5"))
    cheetah = sac["cells"]["halfcheetah-first"]
    assert cheetah["complete"] and cheetah["meets_share"] and cheetah["meets_p"] and cheetah["steps"] == [400_000]
    # PPO collects whole rollouts of 4096 steps, so its trials ran past the 1e6 budget: not the check
    over = [
        name
        for name, r in rows.items()
        if any(max(c["steps"], default=0) > check.MAX_STEPS for c in r["cells"].values())
    ]
    assert [name.split(",")[0] for name in over] == ["`ppo`"] and rows[over[0]]["verdict"].startswith("not the check")
    # BENCHMARKS.md's table is the one the command prints from these files
    assert check.table(body) in (paths.CHECKOUT / "BENCHMARKS.md").read_text()
