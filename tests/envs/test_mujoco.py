"""MuJoCo variants: parameters read back from the compiled model, dynamics equal or not, set_state."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from algos.demonstrations import DemonstrationSet, rollout
from envs import MUJOCO_SETTINGS, get_setting
from envs.mujoco import apply_changes
from envs.physics import get_state, set_state

MUJOCO = list(MUJOCO_SETTINGS)
DEFAULT_GEAR = {"bthigh": 120, "bshin": 90, "bfoot": 60, "fthigh": 120, "fshin": 60, "ffoot": 30}


def model_of(variant):
    env = variant.make()
    env.reset(seed=0)
    return env, env.unwrapped.model


def name_id(model, obj, name):
    return mujoco.mj_name2id(model, obj, name)


@pytest.mark.parametrize(
    "variant", [v for s in MUJOCO for v in (s.imitator, *(d.variant for d in s.demonstrators))], ids=lambda v: v.name
)
def test_parameter_read_back_from_compiled_model_equals_the_table(variant):
    env, model = model_of(variant)
    p = dict(variant.params)
    if "foot_friction" in p:
        for g in ("foot_geom", "foot_left_geom"):
            assert model.geom_friction[name_id(model, mujoco.mjtObj.mjOBJ_GEOM, g), 0] == pytest.approx(
                p["foot_friction"]
            )
    for leg, joints in (("front", ("fthigh", "fshin", "ffoot")), ("back", ("bthigh", "bshin", "bfoot"))):
        scale = p.get(f"{leg}_gear_scale", 1.0) if any(k.endswith("gear_scale") for k in p) else None
        if scale is None:
            continue
        for a in joints:
            gear = model.actuator_gear[name_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a), 0]
            assert gear == pytest.approx(DEFAULT_GEAR[a] * scale)
    if "rot3_range_deg" in p:
        for joint, key in (("motor2_rot", "rot3_range_deg"), ("motor1_rot", "rot2_range_deg")):
            rng = np.rad2deg(model.jnt_range[name_id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)])
            assert rng == pytest.approx([-p[key], p[key]])
    if "gravity" in p:
        assert model.opt.gravity == pytest.approx([0, 0, -p["gravity"]])
    # observations keep the root x position: qpos ++ (clipped) qvel
    assert env.observation_space.shape == (model.nq + model.nv,)


def _contact_state(env, setting_env: str) -> np.ndarray:
    """A state where the changed parameter acts: feet on the floor, or a joint past +-10 deg."""
    env.reset(seed=3)
    if setting_env == "Swimmer":
        state = get_state(env)
        state[4] = np.deg2rad(30.0)  # motor2_rot (rot3): beyond +-10, within +-100
        state[3] = np.deg2rad(30.0)  # motor1_rot (rot2)
        return state
    for _ in range(30):
        env.step(np.zeros(env.action_space.shape))
    return get_state(env)


def _advance(variant, state, actions) -> np.ndarray:
    env = variant.make()
    env.reset(seed=0)
    obs = set_state(env, state)
    for a in actions:
        obs = env.step(a)[0]
    return obs


@pytest.mark.parametrize("setting", MUJOCO, ids=lambda s: s.name)
def test_equal_dynamics_give_identical_next_states_different_ones_do_not(setting):
    env = setting.imitator.make()
    state = _contact_state(env, setting.env)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(5, *env.action_space.shape))
    ref = _advance(setting.imitator, state, actions)
    twin = gym.make(setting.imitator.gym_id)  # a second, independent instance
    twin.reset(seed=9)
    set_state(twin, state)
    for a in actions:
        twin_obs = twin.step(a)[0]
    assert np.array_equal(twin_obs, ref)
    for d in setting.demonstrators:
        got = _advance(d.variant, state, actions)
        if dict(d.variant.params) == dict(setting.imitator.params):
            assert np.array_equal(got, ref), d.name
        else:
            assert not np.allclose(got, ref, atol=1e-6), d.name


@pytest.mark.parametrize("name", ["walker2d-first", "hopper", "swimmer", "halfcheetah-first"])
def test_imitator_put_onto_a_stored_demonstration_state_observes_the_stored_observation(name, tmp_path):
    setting = get_setting(name)
    demo_env = setting.demonstrators[2].variant.make(max_episode_steps=60)
    rng = np.random.default_rng(1)
    tr = rollout(demo_env, lambda obs: rng.uniform(-1, 1, demo_env.action_space.shape), seed=5)
    path = tmp_path / "d.npz"
    DemonstrationSet(name, setting.demonstrators[2].name, demo_env.spec.id, (tr,)).save(path)
    stored = DemonstrationSet.load(path).trajectories[0]
    imitator = setting.imitator.make()
    imitator.reset(seed=0)
    for t in (0, len(stored) // 2, len(stored)):
        obs = set_state(imitator, stored.states[t])
        assert np.allclose(obs, stored.observations[t], atol=1e-12), t


def test_ours_gets_what_the_label_free_rule_chose_and_only_ours_tuned_the_label_chosen_options():
    from algos.config import FmdpConfig, WeightConfig
    from harness.config import make_trial_config

    paper_fmdp = {k: v for k, v in FmdpConfig().model_dump().items() if k not in ("steps", "batch_steps", "n_envs")}
    positions_only = {"swimmer", "halfcheetah-first", "halfcheetah-second", "hopper"}
    assert positions_only < {s.name for s in MUJOCO}
    for setting in MUJOCO:
        # ours gets what the label-free rule chose (Hopper and both HalfCheetahs: positions only,
        # adaptive sigma; Walker2d first: t/T conditioning, D / E, adaptive sigma; Walker2d second:
        # 8 windows; Swimmer: positions only, 8 windows, adaptive sigma), no more
        rule_chose = {
            "swimmer": ({"velocities": "ignore", "windows": 8}, WeightConfig(sigma="adaptive")),
            "hopper": ({"velocities": "ignore"}, WeightConfig(sigma="adaptive")),
            "halfcheetah-first": ({"velocities": "ignore"}, WeightConfig(sigma="adaptive")),
            "halfcheetah-second": ({"velocities": "ignore"}, WeightConfig(sigma="adaptive")),
            "walker2d-first": ({"conditioning": "time"}, WeightConfig(sigma="adaptive", distance="relative")),
            "walker2d-second": ({"windows": 8}, WeightConfig()),
        }.get(setting.name, ({}, WeightConfig()))
        for method in ("ours", "ours-paper", "gail", "oracle", "infeasible", "id_feas", "ral"):
            cfg = make_trial_config({"setting": setting.name, "method": method})
            fmdp, weights = rule_chose if method == "ours" else ({}, WeightConfig())
            expected = {**paper_fmdp, **fmdp}
            assert {k: v for k, v in cfg.fmdp.model_dump().items() if k in paper_fmdp} == expected, method
            assert cfg.weights == weights, method
            assert cfg.fmdp.steps == 100_000 and cfg.gaifo.steps == 1_000_000  # the shared MuJoCo budgets
        cfg = make_trial_config({"setting": setting.name, "method": "ours-tuned"})
        if setting.name in positions_only:
            assert (cfg.fmdp.velocities, cfg.weights.sigma) == ("ignore", "adaptive"), setting.name
        elif setting.name == "walker2d-first":  # t/T conditioning, D / E, the adaptive sigma
            assert (cfg.fmdp.velocities, cfg.fmdp.conditioning) == ("count", "time")
            assert (cfg.weights.distance, cfg.weights.sigma) == ("relative", "adaptive")
        else:  # Walker2d second (friction shows in slip, a velocity): the full state, the paper's sigma
            assert (cfg.fmdp.velocities, cfg.weights.sigma) == ("count", 5.0), setting.name
        if setting.name != "walker2d-first":
            assert (cfg.fmdp.conditioning, cfg.weights.distance) == ("initial", "raw"), setting.name
        assert cfg.fmdp.windows == (8 if setting.name in ("walker2d-second", "swimmer") else 1), setting.name
        assert cfg.fmdp.steps == 100_000 and cfg.gaifo.steps == 1_000_000
    pinned = make_trial_config(
        {
            "setting": "swimmer",
            "method": "ours-tuned",
            "weights": {"sigma": 5},
            "fmdp": {"velocities": "count", "windows": 1},
        }
    )
    assert (pinned.fmdp.velocities, pinned.weights.sigma, pinned.fmdp.windows, pinned.fmdp.steps) == (
        "count",
        5.0,
        1,
        100_000,
    )


def test_making_every_variant_writes_nothing_into_the_working_directory(tmp_path, monkeypatch):
    """gymnasium's HalfCheetah XML carries the deprecated ``settotalmass``, over which MuJoCo
    writes MUJOCO_LOG.TXT into the working directory on every compile; the variants compile
    without it and apply the total mass to the compiled model."""
    monkeypatch.chdir(tmp_path)
    for setting in MUJOCO:
        for variant in (setting.imitator, *(d.variant for d in setting.demonstrators)):
            variant.make().close()
    assert list(tmp_path.iterdir()) == []


def test_the_total_mass_on_the_compiled_model_is_the_compilers(tmp_path, monkeypatch):
    """HalfCheetah compiled without ``settotalmass`` and given its total mass afterwards has the
    masses and inertias of gymnasium's own model and steps exactly as it does."""
    from gymnasium.envs.mujoco.half_cheetah_v5 import HalfCheetahEnv

    monkeypatch.chdir(tmp_path)  # gymnasium's own compile writes its warning log here
    ours = get_setting("halfcheetah-first").demonstrators[2].variant.make().unwrapped
    theirs = HalfCheetahEnv(exclude_current_positions_from_observation=False)
    apply_changes(
        theirs.model, theirs.data, get_setting("halfcheetah-first").demonstrators[2].variant.kwargs["changes"]
    )
    assert np.array_equal(ours.model.body_mass, theirs.model.body_mass) and ours.model.body_mass.sum() == pytest.approx(
        14
    )
    assert np.array_equal(ours.model.body_inertia, theirs.model.body_inertia)
    rng = np.random.default_rng(0)
    a_obs, b_obs = ours.reset(seed=3)[0], theirs.reset(seed=3)[0]
    assert np.array_equal(a_obs, b_obs)
    for _ in range(50):
        act = rng.uniform(-1, 1, 6)
        assert np.array_equal(ours.step(act)[0], theirs.step(act)[0])
