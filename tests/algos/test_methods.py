"""The method registry (algos.trial.METHODS): a method is one entry, and the rest follows from it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from algos.trial import METHODS, Method, trial_weights
from harness.config import make_trial_config
from harness.errors import UsageError


def test_every_method_has_weights_from_stage_1_or_a_baseline():
    for m in METHODS.values():
        assert m.uses_fmdp != (m.baseline is not None), m.name
        assert m.stage1_options in (None, "label_free", "tuned"), m.name


def test_an_unknown_method_is_refused_naming_the_known_ones():
    with pytest.raises(UsageError, match="unknown method 'nope'.*ours-paper"):
        make_trial_config({"setting": "pointmass", "method": "nope"})


def test_a_method_added_to_the_registry_alone_trains_from_the_command_line(harness_home, monkeypatch, capsys):
    """Uniform weights under another name: registered, nothing else touched, it validates, weighs
    and trains through ``harness train`` exactly as gail (the same weights, seed and budget)."""
    from harness.cli import main

    uniform = Method(
        "uniform-again",
        "uniform weights under another name",
        baseline=lambda setting, demos, cfg: {n: np.ones(len(ds)) for n, ds in demos.items()},
        estimates_feasibility=False,
    )
    monkeypatch.setitem(METHODS, uniform.name, uniform)
    cfg = make_trial_config({"setting": "pointmass", "method": "uniform-again", "demo_percentage": 50})
    from algos.pipeline import load_demonstrations
    from envs import get_setting
    from harness import paths

    full = load_demonstrations(get_setting("pointmass"), paths.data_dir())
    tw = trial_weights(cfg, full)
    assert {n: len(w) for n, w in tw.weights.items()} == {n: len(ds) for n, ds in tw.demos.items()}
    assert all(len(tw.demos[n]) == round(len(full[n]) * 0.5) for n in full)  # the trial's subset

    outs = {}
    for method in ("uniform-again", "gail"):
        assert main(["train", "pointmass", "--method", method, "--steps", "400", "--json"]) == 0
        outs[method] = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert outs["uniform-again"]["method"] == "uniform-again"
    for key in ("expected_return", "curve", "mean_weights", "env_steps"):
        assert outs["uniform-again"][key] == outs["gail"][key], key
