"""Each setting's option fragments (algos.presets): one per setting, validated, with a reason."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from algos.presets import OPTIONS, Fragment, SettingOptions
from envs import SETTINGS


def test_every_setting_has_its_fragments_each_with_a_reason():
    assert set(OPTIONS) == set(SETTINGS)
    for name, opts in OPTIONS.items():
        for fragment in (opts.budget, opts.label_free, opts.tuned):
            assert fragment.reason.strip(), name
            assert fragment.evidence.strip() or not fragment.options(), name  # options need their evidence


def test_a_fragment_is_checked_against_its_stage_schema():
    with pytest.raises(ValidationError, match="gamma_f"):
        Fragment(reason="x", fmdp={"gamma_f": 2.0})
    with pytest.raises(ValidationError, match="gamma"):
        Fragment(reason="x", fmdp={"gamma": 0.9})  # misspelt: not a field of FmdpConfig
    with pytest.raises(ValueError, match="stage 1's"):
        SettingOptions(Fragment(reason="b"), tuned=Fragment(reason="t", gaifo={"steps": 10}))
    with pytest.raises(ValidationError, match="horizon"):
        Fragment(reason="x", id_feas={"horizon": "half"})
    with pytest.raises(ValueError, match="stage 1's"):
        SettingOptions(Fragment(reason="b"), label_free=Fragment(reason="l", id_feas={"horizon": 5}))


def test_id_feas_replays_in_pieces_everywhere_and_a_trial_can_say_otherwise():
    from harness.config import make_trial_config

    for setting in ("pointmass", "hopper", "walker2d-first", "halfcheetah-first", "swimmer", "panda"):
        assert make_trial_config({"setting": setting, "method": "id_feas"}).id_feas.horizon == "reference"
    given = {"setting": "hopper", "method": "id_feas", "id_feas": {"horizon": "full"}}
    assert make_trial_config(given).id_feas.horizon == "full"
