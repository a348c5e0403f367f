"""Every benchmark script that takes a setting refuses an unknown one: one error line, exit 2."""

import sys

import pytest

from tests.conftest import benchmark_module

SCRIPTS = {
    "backbones": "--setting",
    "eval_throughput": "--setting",
    "expert_transfer": "--settings",
    "feasibility_parallelism": "--setting",
    "feasibility_ranking": "--settings",
    "gaifo_throughput": "--setting",
    "goal_vae_stall": "--setting",
    "id_feas_horizon": "--settings",
    "method_cost": "--setting",
    "misleading": "--setting",
    "positive_control": "--setting",
    "scoring_throughput": "--setting",
    "sigma_sensitivity": "--settings",
    "unequal_lengths": "--settings",
}


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_an_unknown_setting_is_refused_before_anything_runs(script, monkeypatch, capsys, tmp_path):
    monkeypatch.chdir(tmp_path)
    main = benchmark_module(script).main
    monkeypatch.setattr(sys, "argv", [f"{script}.py", SCRIPTS[script], "nosuch"])
    with pytest.raises(SystemExit) as stop:
        main()
    assert stop.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "invalid choice: 'nosuch'" in captured.err.strip().splitlines()[-1]
    assert not any(tmp_path.iterdir())  # nothing written
