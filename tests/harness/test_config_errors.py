"""Bad input: one clear line on stderr, exit code 2, nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import leaf_parsers, point_home_at
from tests.conftest import run_cli as _run_cli

REPO = Path(__file__).resolve().parents[2]

CASES = [
    (["feasibility", "nowhere"], "unknown setting 'nowhere'"),
    (["feasibility", "pointmass", "--sigma", "0"], "weights.sigma"),
    (["feasibility", "pointmass", "--sigma", "-2"], "weights.sigma"),
    (["feasibility", "pointmass", "--gamma-f", "0"], "fmdp.gamma_f"),
    (["feasibility", "pointmass", "--gamma-f", "1.01"], "fmdp.gamma_f"),
    (["feasibility", "pointmass", "--windows", "0"], "fmdp.windows"),
    (["feasibility", "pointmass", "--rollouts", "0"], "fmdp.rollouts"),
    (["train", "nowhere", "--method", "gail"], "unknown setting"),
    (["train", "pointmass", "--method", "gail", "--steps", "-5"], "gaifo.steps"),
    (["report", "nope"], "no MLflow store under"),
    (["report", "results/nowhere"], "no results file results/nowhere"),
    (["report", str(REPO / "results" / "pointmass-power"), "--out", str(REPO / "README.md")], "README.md is a file"),
    (
        ["report", str(REPO / "results" / "pointmass-power"), "--out", str(REPO / "README.md" / "r")],
        "a file, not a folder",
    ),
    (["sweep", "nowhere.yaml"], "sweep spec nowhere.yaml does not exist"),
    (["sweep", str(REPO / "sweeps")], "is a folder, not a YAML file"),
    (["demos", "build", "nowhere"], "unknown setting 'nowhere'"),
    (["demos", "build", "pointmass", "--count", "0"], "--count must be >= 1"),
    (["demos", "build", "pointmass", "--draw", "-1"], "--draw must be >= 0"),
    (["demos", "list", "nowhere"], "unknown setting 'nowhere'"),
    (["demos", "list", "pointmass", "--draw", "-1"], "--draw must be >= 0"),
    (["demos", "list", "pointmass"], "no demonstrations of pointmass in"),
    (["demos", "import", "hopper", "nobody", "."], "setting 'hopper' has no demonstrator 'nobody'"),
    (["demos", "import", "hopper", "gravity9.8", "nowhere.hdf5"], "nowhere.hdf5 does not exist"),
    (["experts", "train", "nowhere"], "unknown setting 'nowhere'"),
    (["experts", "train", "hopper", "--steps", "0"], "--steps must be in 1..1e+10"),
    (["experts", "train", "hopper", "--variant", "Nope"], "unknown variant 'Nope'"),
    (["experts", "train", "hopper", "--seeds", "1", "1"], "--seeds repeats a seed"),
    (["experts", "train", "hopper", "--seed", "-1"], "a seed must be in 0..4294967295"),
    (["experts", "list", "nowhere"], "unknown setting 'nowhere'"),
]
"""Refused by a command, each through ``harness.cli.main`` in-process (the command line's own
exit path is checked in a subprocess by ``test_yaml_that_does_not_parse``)."""

PARSER_CASES = [
    (["demo", "--seeds", "3"], "unrecognized arguments: --seeds 3"),
    (["settings", "--json", "x"], "unrecognized arguments: x"),
    (["feasibility", "pointmass", "--metric", "hamming"], "argument --metric: invalid choice: 'hamming'"),
    (["feasibility", "pointmass", "--distance", "scaled"], "argument --distance: invalid choice"),
    (["feasibility", "pointmass", "--rl", "dqn"], "argument --rl: invalid choice"),
    (["train", "pointmass", "--imitation", "bc"], "argument --imitation: invalid choice"),
    (["train", "pointmass", "--method", "magic"], "argument --method: invalid choice: 'magic'"),
    (["experts", "train", "hopper", "--algorithm", "td3"], "argument --algorithm: invalid choice: 'td3'"),
    (["ui", "--port", "99999"], "argument --port: a port is 1..65535"),
    (["ui", "--port", "-1"], "argument --port: a port is 1..65535"),
    (["report", "demo", "--run-id", "x' OR '1"], "argument --run-id: an MLflow run id is letters and digits"),
    (["report", "demo", "--reference", "magic"], "argument --reference: invalid choice: 'magic'"),
]
"""Refused by the command line's parser, before any command runs."""

COMMITTED = [REPO / name for name in ("experts", "results", "sweeps", "docs")]
"""The repository's committed folders: no bad input may touch them."""


def _tree(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``root`` with its size and modification time."""
    return {str(f.relative_to(root)): (f.stat().st_size, f.stat().st_mtime_ns) for f in root.rglob("*") if f.is_file()}


ENVIRONMENT_CASES = [
    ({"MLFLOW_TRACKING_URI": "bogus://x"}, ["report", "demo"], "has the scheme 'bogus', which is no MLflow store"),
    (
        {"MLFLOW_TRACKING_URI": "sqlite:///nowhere/mlflow.db"},
        ["report", "demo"],
        "no MLflow store at nowhere/mlflow.db",
    ),
    ({"MLFLOW_TRACKING_URI": "sqlite:///nowhere/mlflow.db"}, ["ui"], "no MLflow store at nowhere/mlflow.db"),
    ({"MLFLOW_TRACKING_URI": "file:///nowhere"}, ["ui"], "is a file store, which MLflow 3 no longer opens"),
    ({"MLFLOW_TRACKING_URI": "mysql+pymysql://u:pw@127.0.0.1:9/x"}, ["report", "demo"], "driver 'pymysql'"),
    (
        {"MLFLOW_TRACKING_URI": "http://127.0.0.1:9"},
        ["sweep", str(REPO / "sweeps" / "demo.yaml")],
        "cannot reach the MLflow",
    ),
    ({"RAY_ADDRESS": "127.0.0.1:9"}, ["sweep", str(REPO / "sweeps" / "demo.yaml")], "cannot reach the Ray cluster"),
    ({"RAY_ADDRESS": "127.0.0.1:9"}, ["experts", "train", "hopper"], "cannot reach the Ray cluster"),
    ({"RAY_ADDRESS": "bogus://x"}, ["sweep", str(REPO / "sweeps" / "demo.yaml")], "has the scheme 'bogus'"),
    ({"RAY_ADDRESS": "somehost"}, ["sweep", str(REPO / "sweeps" / "demo.yaml")], "'somehost' is not host:port"),
]
"""Refused for what the environment names: a tracking store this MLflow cannot use or read, a
cluster that accepts no connection (port 9 is closed here)."""


@pytest.mark.parametrize(
    "env,args,needle",
    [({}, args, needle) for args, needle in CASES + PARSER_CASES] + ENVIRONMENT_CASES,
    ids=lambda v: (
        " ".join(v)
        if isinstance(v, list)
        else " ".join(f"{k}={x}" for k, x in v.items())
        if isinstance(v, dict)
        else ""
    ),
)
def test_every_command_refuses_bad_input_with_one_line_and_writes_nothing(
    env, args, needle, home, tmp_path, monkeypatch, capsys
):
    """One line naming the problem on stderr, exit code 2, and no file written: not in the
    harness home, not in the working folder, not in the repository's committed folders.

    In this process, except where the environment names a Ray cluster: a process that has Ray
    already (another test's local Ray) uses the one it has, so that case runs in a new one."""
    import ray

    from harness.cli import main

    for key, value in env.items():
        monkeypatch.setenv(key, value)
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    before = [_tree(folder) for folder in COMMITTED]
    if "RAY_ADDRESS" in env and ray.is_initialized():
        proc = _run_cli(args, home, timeout=120, env=env, cwd=cwd)
        code, err = proc.returncode, proc.stderr
    else:
        try:
            code = main(args)
        except SystemExit as stop:
            code = stop.code
        err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and needle in err, err
    assert not home.exists() and not any(cwd.iterdir())
    assert [_tree(folder) for folder in COMMITTED] == before


def test_the_table_covers_every_command():
    from harness.cli import build_parser

    cases = [args for args, _ in CASES + PARSER_CASES]
    covered = {" ".join(args[:2]) for args in cases} | {args[0] for args in cases}
    missing = [leaf.prog for leaf in leaf_parsers(build_parser()) if leaf.prog.split(" ", 1)[1] not in covered]
    assert not missing, f"no bad-input case for {missing}"


def run_cli(args, home):
    return _run_cli(args, home, timeout=120)


@pytest.fixture
def home(tmp_path, monkeypatch):
    """An empty harness home (not yet created) that every path of an in-process command points into."""
    return point_home_at(tmp_path / "home", monkeypatch)


def _refused(args, capsys) -> str:
    """Run ``harness ARGS`` in-process: exit code 2 and one line on stderr, which it returns."""
    from harness.cli import main

    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_yaml_that_does_not_parse(tmp_path):
    spec = tmp_path / "broken.yaml"
    spec.write_text("experiment: x\nbase: {setting: pointmass\ngrid: [\n")
    proc = run_cli(["sweep", str(spec)], tmp_path / "home")
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "does not parse as YAML" in proc.stderr
    assert not (tmp_path / "home").exists()


@pytest.mark.parametrize(
    "body,needle",
    [
        ("experiment: x\nbase: {setting: pointmass}\ngrid: {weights.sigma: [1.0, -1.0]}\n", "weights.sigma"),
        ("experiment: x\nbase: {setting: pointmass, fmdp: {gamma: 0.9}}\n", "fmdp.gamma"),
        ("experiment: x\nbase: {setting: pointmass}\nresources: {trial_cpus: 0}\n", "resources.trial_cpus"),
        ("experiment: x\nbase: {setting: mars}\n", "unknown setting 'mars'"),
        ("- just\n- a list\n", "mapping"),
    ],
)
def test_bad_sweep_specs(body, needle, tmp_path, home, capsys):
    spec = tmp_path / "spec.yaml"
    spec.write_text(body)
    assert needle in _refused(["sweep", str(spec)], capsys)
    assert not home.exists()


def test_missing_and_corrupt_demonstration_files(home, capsys):
    from algos.pipeline import load_demonstrations
    from envs import get_setting
    from harness import paths

    load_demonstrations(get_setting("pointmass"), paths.data_dir())  # the point mass builds its own
    (paths.data_dir() / "pointmass" / "ghost.npz").write_bytes(b"\x00garbage")
    err = _refused(["train", "pointmass", "--method", "gail", "--steps", "100"], capsys)
    assert "ghost.npz" in err and "corrupt" in err
    spec = home.parent / "spec.yaml"
    spec.write_text("experiment: corrupt\nbase: {setting: pointmass}\n")
    err = _refused(["sweep", str(spec)], capsys)
    assert "ghost.npz" in err and "corrupt" in err
    assert sorted(p.name for p in home.iterdir()) == ["data"]  # no Tune storage, lock, MLflow store or log


MEANINGLESS = [
    ("weights: {sigma: .inf}", "weights.sigma", "finite"),
    ("gaifo: {learning_rate: .inf}", "gaifo.learning_rate", "finite"),
    ("gaifo: {log_std_init: .nan}", "gaifo.log_std_init", "finite"),
    ("fmdp: {gamma_f: 1.0e-300}", "fmdp.gamma_f", "greater than or equal to 0.01"),
    ("fmdp: {steps: 1.0e+30}", "fmdp.steps", ""),
    ("gaifo: {steps: 100000000000000}", "gaifo", "steps must be <= 1e+10"),
    ("gaifo: {disc_hidden: []}", "gaifo", "disc_hidden must be one or more layer sizes"),
    ("fmdp: {hidden: [0]}", "fmdp", "hidden must be one or more layer sizes"),
    ("fmdp: {hidden: [-5]}", "fmdp", "hidden must be one or more layer sizes"),
    ("gaifo: {n_envs: 1000000}", "gaifo.n_envs", "less than or equal to 256"),
    ("gaifo: {sac: {gradient_steps: 0}}", "gaifo.sac.gradient_steps", "or -1 for one per environment step"),
    ("seed: true", "seed", "valid integer"),
    ("seed: 18446744073709551616", "seed", "less than or equal to 4294966"),
    ("seed: 4294967", "seed", "less than or equal to 4294966"),  # its f-MDPs' seeds would pass 2^32 - 1
    ("demo_draw: -1", "demo_draw", "greater than or equal to 0"),
]


def test_the_line_counts_the_other_failing_fields_not_a_unions_members(tmp_path):
    """sigma is a number or a name: an infinite sigma fails both members of that union, which is
    one field; a second bad field is named."""
    from harness.config import load_sweep_spec
    from harness.errors import UsageError

    spec = tmp_path / "spec.yaml"
    for line, more in (("weights: {sigma: .inf}", False), ("weights: {sigma: .inf}, fmdp: {gamma_f: 2}", True)):
        spec.write_text(f"experiment: x\nbase: {{setting: pointmass, {line}}}\n")
        with pytest.raises(UsageError) as err:
            load_sweep_spec(spec).trials()
        message = str(err.value)
        assert "weights.sigma" in message and "\n" not in message, message
        assert ("; and 1 more field (" in message and "fmdp.gamma_f" in message) if more else "more" not in message


@pytest.mark.parametrize("line,field,words", MEANINGLESS)
def test_meaningless_values_are_refused_by_validation(line, field, words, tmp_path):
    """Values a schema's types allow but no trial can mean: infinities and NaN, a discount that
    vanishes, counts past what a machine runs, empty or non-positive layers, a seed that is a
    boolean or past 2^32 - 1; each one error naming its field."""
    from harness.config import load_sweep_spec
    from harness.errors import UsageError

    spec = tmp_path / "spec.yaml"
    spec.write_text(f"experiment: x\nbase: {{setting: pointmass, {line}}}\n")
    with pytest.raises(UsageError) as err:
        load_sweep_spec(spec).trials()
    message = str(err.value)
    assert f"config field {field}" in message and words in message and "\n" not in message, message


@pytest.mark.parametrize(
    "body,needle",
    [
        ("experiment: x\nbase: {setting: pointmass}\ngrid: {seed: [0, 0]}\n", "grid seed lists 0 more than once"),
        ("experiment: x\nbase: {setting: pointmass}\ngrid: {seed: []}\n", "grid seed lists no value"),
        ('experiment: "../../../x"\nbase: {setting: pointmass}\n', "config field experiment"),
        ('experiment: ".hidden"\nbase: {setting: pointmass}\n', "config field experiment"),
        ('experiment: "a/b"\nbase: {setting: pointmass}\n', "config field experiment"),
        (  # sail is a stage 2 of its own: GAIfO's budget is nothing to it, so its two points are one trial
            "experiment: x\nbase: {setting: pointmass}\ngrid: {method: [sail, gail], gaifo.steps: [1000, 2000]}\n",
            r"grid points 1 and 2 are one trial \(pointmass sail seed 0\): they differ only in gaifo.steps, "
            "which a sail trial does not read",
        ),
        (  # gail has no stage 1
            "experiment: x\nbase: {setting: pointmass}\ngrid: {weights.sigma: [1, 5], method: [ours, gail]}\n",
            "grid points 2 and 4 are one trial .* differ only in weights.sigma, which a gail trial does not read",
        ),
    ],
)
def test_grids_with_repeated_points_and_names_that_are_paths_are_refused(body, needle, tmp_path):
    from harness.config import load_sweep_spec
    from harness.errors import UsageError

    spec = tmp_path / "spec.yaml"
    spec.write_text(body)
    with pytest.raises(UsageError, match=needle):
        load_sweep_spec(spec).trials()


def test_a_spec_that_is_not_text_and_a_home_that_is_a_file(tmp_path):
    from harness.config import load_sweep_spec
    from harness.errors import UsageError

    spec = tmp_path / "spec.yaml"
    spec.write_bytes(b"experiment: x\n\xff\xfe\n")
    with pytest.raises(UsageError, match="is not UTF-8 text"):
        load_sweep_spec(spec)
    home = tmp_path / "a-file"
    home.write_text("")
    proc = run_cli(["settings"], home)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "is a file, not a folder" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_credentials_never_reach_a_printed_uri():
    from harness.paths import redacted

    assert redacted("https://bob:s3cret@mlflow.example:5000/x") == "https://***@mlflow.example:5000/x"
    assert redacted("http://token@host/x") == "http://***@host/x"
    assert redacted("sqlite:////tmp/mlflow.db") == "sqlite:////tmp/mlflow.db"


def test_resume_with_nothing_to_resume_writes_nothing(tmp_path, home, capsys):
    spec = tmp_path / "spec.yaml"
    spec.write_text("experiment: nothing-here\nbase: {setting: pointmass}\n")
    assert "no interrupted sweep 'nothing-here'" in _refused(["sweep", str(spec), "--resume"], capsys)
    assert not home.exists()


def test_demos_build_under_another_home_says_where_the_committed_experts_are(home, capsys):
    """HARNESS_HOME moves the experts too: the error names the checkout's committed ones."""
    from harness import paths

    err = _refused(["demos", "build", "hopper"], capsys)
    assert f"no expert for Hopper-gravity15 in {home / 'experts'}" in err
    assert (
        f"HARNESS_HOME is set, so the checkout's committed experts are not read: copy {paths.CHECKOUT / 'experts'}"
        in err
    )
    assert not home.exists()


def _interrupted_state(home: Path, spec_file: Path, with_trials: bool) -> tuple[Path, list[dict]]:
    """The sweep folder of an interrupted sweep of ``spec_file``, as the version that started it
    left it: its state (with or without the trial configs) and an empty done-marker folder."""
    import json

    from harness.config import load_sweep_spec
    from harness.sweep import DONE_DIR, SWEEP_STATE, sweep_dir

    spec = load_sweep_spec(spec_file)
    trials = [t.model_dump(mode="json") for t in spec.trials()]
    folder = sweep_dir(spec.experiment)
    (folder / DONE_DIR).mkdir(parents=True)
    state = {"spec": spec.model_dump(mode="json"), "parent_run_id": "0" * 32, "git_commit": "abc1234"}
    if with_trials:
        state["trials"] = trials
    (folder / SWEEP_STATE).write_text(json.dumps(state))
    return folder, trials


def test_resume_by_a_version_that_resolves_the_trials_otherwise_is_refused(tmp_path, home, capsys):
    """A config field added since the sweep started changes every trial's key: resumed, every
    finished trial would train again, so the resume is refused, naming the field."""
    import json

    from harness.sweep import SWEEP_STATE

    spec = tmp_path / "spec.yaml"
    spec.write_text("experiment: upgraded\nbase: {setting: pointmass}\ngrid: {seed: [0, 1]}\n")
    folder, trials = _interrupted_state(home, spec, with_trials=True)
    state = json.loads((folder / SWEEP_STATE).read_text())
    for t in state["trials"]:  # the older version had no such field
        del t["gaifo"]["step_decay_of"]
    (folder / SWEEP_STATE).write_text(json.dumps(state))
    before = _tree(home)
    err = _refused(["sweep", str(spec), "--resume"], capsys)
    assert "resolves the trials of 'upgraded' differently" in err
    assert "gaifo.step_decay_of: absent then, 'bound' now" in err and "(commit abc1234)" in err
    assert _tree(home) == before


def test_a_spec_that_pins_a_changed_default_at_the_value_its_sweep_ran_resumes(tmp_path, home, capsys):
    """An interrupted id_feas sweep that ran under the earlier default of ``id_feas.network``: its
    spec, pinning that value, resolves to the trials it started (their keys match), so the resume
    is not refused for the spec's new line; a pin of another value, the grid in another order or
    a change outside the trials is refused as a changed spec (not as another harness version)."""
    import json

    from harness.config import load_sweep_spec
    from harness.sweep import SWEEP_STATE, _check_resumable

    spec = tmp_path / "spec.yaml"
    spec.write_text("experiment: pinned\nbase: {setting: pointmass, method: id_feas}\ngrid: {seed: [0, 1]}\n")
    folder, _ = _interrupted_state(home, spec, with_trials=True)
    state = json.loads((folder / SWEEP_STATE).read_text())
    for t in state["trials"]:  # started under the earlier default
        t["id_feas"]["network"] = "residual"
    (folder / SWEEP_STATE).write_text(json.dumps(state))
    pinned = "experiment: pinned\nbase: {setting: pointmass, method: id_feas, id_feas: {network: %s}}\n"
    spec.write_text(pinned % "residual" + "grid: {seed: [0, 1]}\n")
    loaded = load_sweep_spec(spec)
    _check_resumable(loaded, loaded.trials())  # not refused
    for edited in (
        pinned % "mlp" + "grid: {seed: [0, 1]}\n",  # other trials
        pinned % "residual" + "grid: {seed: [1, 0]}\n",  # the same trials, in another order
        pinned % "residual" + "grid: {seed: [0, 1]}\nresources: {trial_cpus: 2}\n",  # outside the trials
    ):
        spec.write_text(edited)
        err = _refused(["sweep", str(spec), "--resume"], capsys)
        assert "the spec of 'pinned' changed since the interrupted run" in err, edited


def test_a_sweep_saved_before_a_field_was_added_at_its_earlier_behaviour_resumes_and_extends(tmp_path, home):
    """The fields of ``ADDED_LATER`` at the value that does what the harness did before them do
    not change a trial's key: such a sweep resumes, its trials replay by their done markers, and
    a longer sweep finds them to go on from; away from that value the trial is another one."""
    import json

    from algos.trial import ADDED_LATER, canonical_trial
    from harness.config import load_sweep_spec
    from harness.sweep import SWEEP_STATE, _check_resumable, _without_budget
    from harness.trial import trial_key

    spec = tmp_path / "spec.yaml"
    spec.write_text("experiment: before-options\nbase: {setting: pointmass}\ngrid: {seed: [0, 1]}\n")
    folder, trials = _interrupted_state(home, spec, with_trials=True)
    state = json.loads((folder / SWEEP_STATE).read_text())
    for t in state["trials"]:  # the older version had none of them
        for section, name in ADDED_LATER:
            del t[section][name]
    (folder / SWEEP_STATE).write_text(json.dumps(state))
    loaded = load_sweep_spec(spec)
    _check_resumable(loaded, loaded.trials())  # not refused
    old, new = state["trials"][1], trials[1]
    assert trial_key(old) == trial_key(new) and _without_budget(old) == _without_budget(new)
    assert canonical_trial(new) == canonical_trial(old) and new["fmdp"]["episode_end"] == "truncated"  # untouched
    assert all(name not in canonical_trial(new)[section] for section, name in ADDED_LATER)
    other = {**new, "fmdp": {**new["fmdp"], "episode_end": "terminated"}}
    assert trial_key(other) != trial_key(new) and canonical_trial(other)["fmdp"]["episode_end"] == "terminated"


def test_every_trial_config_field_and_default_is_one_that_earlier_sweeps_keyed_or_added_later():
    """A trial's key hashes its whole config, so a field added or a default changed would leave
    every earlier sweep unresumable and unextendable. A new field joins algos.trial.ADDED_LATER at
    the value that does what the harness did before it; a changed default joins
    algos.trial.DEFAULT_CHANGED, which keeps the keys of the trials that do not read it, with a
    CHANGELOG line that the trials which read it are new ones (a spec pins the earlier value to
    resume them)."""
    import json
    from pathlib import Path

    from algos.trial import ADDED_LATER, DEFAULT_CHANGED, TrialConfig
    from harness.config import flatten

    now = flatten(TrialConfig.model_validate({"setting": "pointmass"}).model_dump(mode="json"))
    late = {".".join(k): v for k, v in ADDED_LATER.items()}
    assert {k: now[k] for k in late} == late  # each at the default that does what was done before it
    known = json.loads((Path(__file__).parent / "trial_fields.json").read_text())
    now = {k: v for k, v in now.items() if k not in late}
    assert sorted(now.keys() - known.keys()) == [], "new fields: add them to algos.trial.ADDED_LATER"
    assert sorted(known.keys() - now.keys()) == [], "fields removed: earlier sweeps' trials no longer resolve"
    changed = {".".join(k): v for k, v in DEFAULT_CHANGED.items()}
    assert {k: known[k] for k in changed} == {k: earlier for k, (earlier, _) in changed.items()}  # as keyed then
    assert {k: now[k] for k in changed} == {k: default for k, (_, default) in changed.items()}  # the default now
    assert {k: v for k, v in now.items() if known[k] != v and k not in changed} == {}, (
        "defaults changed: earlier sweeps' keys differ (add the field to algos.trial.DEFAULT_CHANGED)"
    )


def test_a_changed_default_keeps_the_key_of_a_trial_that_does_not_read_it():
    """``id_feas.network``'s default changed: an ours, gail, oracle, sail or dcc trial (which
    never reads ``id_feas``) at the new default keys as it did at the earlier one, so their sweeps
    resume; one that pinned another value keeps the key that value gave it; an id_feas or ral
    trial at the new default is another trial."""
    from algos.trial import DEFAULT_CHANGED, TrialConfig, canonical_trial
    from harness.trial import trial_key

    earlier, default = DEFAULT_CHANGED[("id_feas", "network")]
    assert earlier == "residual" != default == TrialConfig(setting="pointmass").id_feas.network

    def dump(method: str, acquisition: bool = False, **id_feas: str) -> dict:
        extra = {"acquisition": {"initial": 2, "budget": 4}} if acquisition else {}
        return TrialConfig(setting="pointmass", method=method, id_feas=id_feas, **extra).model_dump(mode="json")

    for method in ("ours", "gail", "oracle", "ours-paper", "sail", "dcc"):
        assert trial_key(dump(method)) == trial_key(dump(method, network=earlier))
        for other in ("mlp", earlier):  # a pinned value is what it was keyed as
            assert canonical_trial(dump(method, network=other))["id_feas"]["network"] == other
        assert trial_key(dump(method, network="mlp")) != trial_key(dump(method))
    assert trial_key(dump("ours", acquisition=True)) == trial_key(dump("ours", acquisition=True, network=earlier))
    for method in ("id_feas", "ral"):
        assert canonical_trial(dump(method))["id_feas"]["network"] == default
        assert len({trial_key(dump(method, network=n)) for n in ("authors", "residual", "mlp")}) == 3
    assert trial_key(dump("id_feas", acquisition=True)) != trial_key(dump("id_feas", acquisition=True, network=earlier))


def test_resume_of_a_state_without_trials_is_refused_when_no_done_marker_matches(tmp_path, home, capsys):
    from harness.config import load_sweep_spec
    from harness.sweep import DONE_DIR, _check_resumable
    from harness.trial import trial_key

    spec = tmp_path / "spec.yaml"
    spec.write_text("experiment: older\nbase: {setting: pointmass}\ngrid: {seed: [0, 1]}\n")
    folder, trials = _interrupted_state(home, spec, with_trials=False)
    (folder / DONE_DIR / "0123456789abcdef.json").write_text("{}")  # a trial key no trial has now
    err = _refused(["sweep", str(spec), "--resume"], capsys)
    assert "none of the 1 finished trials of 'older' has a trial config this version" in err
    (folder / DONE_DIR / f"{trial_key(trials[1])}.json").write_text("{}")  # one this version resolves
    loaded = load_sweep_spec(spec)
    _check_resumable(loaded, loaded.trials())  # resumable: that trial replays, the other trains


def test_a_second_sweep_of_one_experiment_is_refused_while_the_first_runs(tmp_path, home, capsys):
    """The first sweep holds the experiment's lock (here this test holds it, as a running sweep
    would): the second stops with one line before building or logging anything."""
    from filelock import FileLock

    spec = tmp_path / "spec.yaml"
    spec.write_text("experiment: busy\nbase: {setting: pointmass}\n")
    (home / "tune").mkdir(parents=True)
    with FileLock(str(home / "tune" / ".busy.lock")):
        err = _refused(["sweep", str(spec)], capsys)
        assert {p.relative_to(home).as_posix() for p in home.rglob("*")} == {"tune", "tune/.busy.lock"}
    assert "'busy' is being swept by another process" in err


def test_an_unreachable_cluster_is_refused_before_anything_is_written(tmp_path, home, capsys):
    """Ray itself retries an unreachable address for minutes; the sweep refuses it at once."""
    import socket

    from harness.errors import UsageError
    from harness.sweep import check_reachable

    with socket.socket() as listening:
        listening.bind(("127.0.0.1", 0))
        listening.listen()
        check_reachable(f"127.0.0.1:{listening.getsockname()[1]}")  # something answers: Ray's turn
        check_reachable(f"ray://127.0.0.1:{listening.getsockname()[1]}")
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        closed = s.getsockname()[1]
    check_reachable("auto")  # Ray's own lookup
    check_reachable("local")  # a new local Ray
    with pytest.raises(UsageError, match="is not host:port"):
        check_reachable("127.0.0.1:http")
    spec = tmp_path / "spec.yaml"
    spec.write_text("experiment: far\nbase: {setting: pointmass}\n")
    err = _refused(["sweep", str(spec), "--address", f"127.0.0.1:{closed}"], capsys)
    assert f"cannot reach the Ray cluster at 127.0.0.1:{closed}" in err
    assert not home.exists()


def test_experts_train_refuses_to_continue_an_expert_another_algorithm_trained(home, capsys):
    """A committed PPO expert is not continued by SAC, nor a SAC expert at all (its replay buffer
    is not kept): one line that says to train afresh, before Ray starts or anything is written."""
    import shutil

    from harness import paths

    folder = home / "experts" / "Swimmer-rot3_20"
    shutil.copytree(paths.CHECKOUT / "experts" / "Swimmer-rot3_20", folder)
    before = _tree(home)
    argv = ["experts", "train", "swimmer", "--variant", "Swimmer-rot3_20", "--algorithm", "sac"]
    err = _refused(argv, capsys)
    assert f"the expert in {folder} was trained with ppo, so sac cannot continue it: train afresh with --fresh" in err
    assert _tree(home) == before
    meta = json.loads((folder / "meta.json").read_text())
    (folder / "meta.json").write_text(json.dumps({**meta, "algorithm": "sac"}))
    before = _tree(home)
    err = _refused(argv, capsys)
    assert "is a SAC expert, which is trained from scratch only" in err and "with --fresh" in err
    err = _refused(argv[:-2], capsys)  # PPO, the default, does not continue it either
    assert "was trained with sac, so ppo cannot continue it" in err
    assert _tree(home) == before
