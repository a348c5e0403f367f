"""The configuration reference (docs/CONFIG.md) is the models' own: generated, complete, current."""

from __future__ import annotations

from pathlib import Path

from harness.reference import all_fields, config_reference, field_docs

CONFIG_MD = Path(__file__).resolve().parents[2] / "docs" / "CONFIG.md"


def test_the_committed_reference_is_what_the_models_generate():
    assert CONFIG_MD.read_text() == config_reference(), "docs/CONFIG.md is stale: run `make docs`"


def test_every_field_of_every_section_is_in_the_reference_with_its_docstring():
    import algos.config
    import algos.trial
    import harness.config

    text = config_reference()
    sections = {name: block for name, block in (b.split("\n", 1) for b in text.split("\n### ")[1:])}
    fields = all_fields()
    assert {"TrialConfig", "SweepSpec", "FmdpConfig", "GaifoConfig", "SailConfig", "Search"} <= set(fields)
    for model_name, names in fields.items():
        model = next(
            getattr(m, model_name) for m in (algos.config, algos.trial, harness.config) if hasattr(m, model_name)
        )
        docs = field_docs(model)
        for name in names:
            assert docs.get(name), f"{model_name}.{name} has no docstring"
            row = next((ln for ln in sections[model_name].splitlines() if ln.startswith(f"| `{name}` |")), None)
            assert row is not None, f"{model_name}.{name} is not in the reference"
            assert " ".join(docs[name].split())[:40] in row.replace("\\|", "|")
