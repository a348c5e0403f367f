"""The weightings the paper compares against, checked on the point-mass world's known labels."""

from __future__ import annotations

import numpy as np
import pytest

from algos.baselines import (
    exploration_segments,
    explore,
    fit_inverse_dynamics,
    id_feasibility,
    optimality,
    tracking_errors,
)
from algos.config import IdFeasConfig
from algos.demonstrations import DemonstrationSet
from algos.pipeline import baseline_weights, load_demonstrations
from envs import get_setting
from envs.physics import set_state
from envs.pointmass import STEP_LENGTH

SETTING = get_setting("pointmass")
CFG = IdFeasConfig(explore_steps=4000, epochs=15)


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    return load_demonstrations(SETTING, tmp_path_factory.mktemp("data"))


@pytest.fixture(scope="module", params=["residual", "authors"])
def inverse_model(demos, request):
    """g fitted with each network that recovers actions: the default and the authors' code's."""
    s, a, s_next = explore(SETTING.imitator.make, demos, CFG, seed=0)
    assert s.shape == s_next.shape == (4000, 2) and a.shape == (4000, 2)
    return fit_inverse_dynamics(s, a, s_next, CFG.model_copy(update={"network": request.param}), seed=0)[0]


def test_inverse_model_recovers_the_imitators_action(inverse_model):
    rng = np.random.default_rng(1)
    s = np.column_stack([rng.uniform(-1.5, 1.5, 200), rng.uniform(2, 12, 200)])  # away from the wall
    a = rng.uniform(-1, 1, (200, 2))
    pred = inverse_model.act(s, STEP_LENGTH * a)  # gain 1, no rotation: s' - s = 0.1 a
    assert np.abs(pred - a).mean() < 0.1


def test_the_authors_network_has_a_skip_around_each_of_its_six_hidden_layers():
    import torch

    from algos.nets import ResidualStack

    net = ResidualStack(4, 2, 100)
    linears = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
    assert [tuple(m.weight.shape) for m in linears] == [(100, 4), *[(100, 100)] * 6, (2, 100)]
    x = torch.randn(16, 4)
    with torch.no_grad():
        for layer in net.hidden:
            layer.weight.zero_()
            layer.bias.zero_()
        first = torch.relu(net.first(x))
        assert torch.allclose(net(x), net.last(first))  # a hidden layer giving 0 passes h on unchanged
        net.hidden[2].bias.fill_(1.0)
        assert torch.allclose(net(x), net.last(first + 1.0))  # and one giving relu(W h) adds it to h


def test_id_feas_orders_feasible_demonstrators_first(demos, inverse_model):
    errors = {n: tracking_errors(inverse_model, SETTING.imitator.make, ds, CFG) for n, ds in demos.items()}
    assert max(errors["rotated"].max(), errors["weak"].max()) < 0.05  # feasible: tracked closely
    # the original's normalisation: between the replay errors of held-out random exploration
    segs = exploration_segments(SETTING.imitator.make, demos, CFG, seed=99, segments=CFG.reference_trajectories)
    assert len(segs) == 50 and all(len(tr) <= CFG.segment_steps for tr in segs)
    ref_set = DemonstrationSet("pointmass", "random", SETTING.imitator.gym_id, tuple(segs))
    reference = tracking_errors(inverse_model, SETTING.imitator.make, ref_set, CFG)
    w = id_feasibility(errors, reference)
    mean = {n: float(v.mean()) for n, v in w.items()}
    # replayed in pieces as long as the references, the infeasible ones are tracked worse than the
    # feasible ones; in one piece their error grows past any reference's: 0
    assert min(mean["rotated"], mean["weak"]) > max(mean["fast"], mean["ghost"]), mean
    full = CFG.model_copy(update={"horizon": "full"})
    whole = {n: tracking_errors(inverse_model, SETTING.imitator.make, ds, full) for n, ds in demos.items()}
    mean_whole = {n: float(v.mean()) for n, v in id_feasibility(whole, reference).items()}
    assert min(mean_whole["rotated"], mean_whole["weak"]) > 0.05, mean_whole
    assert max(mean_whole["fast"], mean_whole["ghost"]) == 0.0, mean_whole
    # the authors' bound: 1 at or below the least reference error, 0 from twice the largest one
    # on, or from the largest demonstration error where that is smaller
    lo, hi = reference.min(), reference.max()
    probe = id_feasibility({"x": np.array([lo / 2, hi * 3, hi * 2, (lo + 2 * hi) / 2])}, reference)["x"]
    np.testing.assert_allclose(probe, [1.0, 0.0, 0.0, 0.5])
    near = id_feasibility({"x": np.array([lo, hi, (lo + hi) / 2])}, reference)["x"]
    np.testing.assert_allclose(near, [1.0, 0.0, 0.5])  # the worst demonstration sets the bound
    # the earlier variant: 1 - e / max e over the demonstrations, so the worst one gets 0
    w_max = id_feasibility(errors)
    mean_max = {n: float(v.mean()) for n, v in w_max.items()}
    assert min(mean_max["rotated"], mean_max["weak"]) > max(mean_max["fast"], mean_max["ghost"]), mean_max
    all_w = np.concatenate(list(w_max.values()))
    assert all_w.min() == 0.0 and all_w.max() <= 1.0


def test_ral_compares_returns_with_feasible_neighbours_only(demos):
    # the fast demonstrator (infeasible) earns far more than the feasible rotated and weak ones
    rets = {n: np.array([tr.ret for tr in ds.trajectories]) for n, ds in demos.items()}
    assert rets["fast"].mean() > 2 * max(rets["rotated"].max(), rets["weak"].max())
    labels = {n: np.full(len(ds), 1.0 if n in ("rotated", "weak") else 0.0) for n, ds in demos.items()}
    std = IdFeasConfig(optimality_sigma="std")  # one sigma for both rules, so only the comparison differs
    fair = optimality(demos, std, labels)
    # compared with feasible neighbours only, the best feasible demonstration is not penalised
    # for the infeasible ones' returns; the rest only for falling short of the feasible best
    best = max(rets["rotated"].max(), rets["weak"].max())
    for n in ("rotated", "weak"):
        gap = best - rets[n]
        np.testing.assert_allclose(fair[n], np.exp(-(gap**2) / (2 * std_of(demos) ** 2)))
    assert fair["rotated"].max() == 1.0
    # the earlier nearest-neighbour rule compares them with the fast demonstrations and penalises them
    nearest = optimality(demos, std.model_copy(update={"optimality": "nearest"}))
    assert nearest["rotated"].mean() < fair["rotated"].mean() - 0.05
    # the original's sigma 50 is wide for the point mass's returns: optimality close to 1
    assert np.concatenate(list(optimality(demos, IdFeasConfig(), labels).values())).min() > 0.9
    with pytest.raises(ValueError, match="feasibility"):
        optimality(demos, IdFeasConfig())


def test_ral_compares_only_within_its_radius_and_only_above_the_threshold():
    """Three demonstrations of return 0, 10 and 20 starting at x = 0, 0.5 and 0.6: with radius 0.5
    the first is compared with the second (at 0.5, on the boundary) and not with the third; a
    feasibility exactly at the threshold does not count as feasible."""
    from algos.demonstrations import Trajectory

    def demo(x, ret):
        obs = np.array([[x, 0.0], [x, 0.1]])
        return Trajectory(obs, obs.copy(), np.zeros((1, 2)), np.array([ret]))

    sets = {"a": DemonstrationSet("s", "a", "g", (demo(0.0, 0.0), demo(0.5, 10.0), demo(0.6, 20.0)))}
    config = IdFeasConfig(radius=0.5, optimality_sigma=10.0)

    def gauss(gap):
        return float(np.exp(-(gap**2) / (2 * 10.0**2)))

    got = optimality(sets, config, {"a": np.array([1.0, 1.0, 1.0])})["a"]
    # 0 against 10 (0.5 away: in), not 20 (0.6 away); 10 against 20 (0.1 away); 20 is the best near it
    np.testing.assert_allclose(got, [gauss(10.0), gauss(10.0), 1.0])
    at = optimality(sets, config, {"a": np.array([1.0, config.feasible_threshold, 1.0])})["a"]
    # the second is not feasible at the threshold: the first has no feasible neighbour above it
    np.testing.assert_allclose(at, [1.0, gauss(10.0), 1.0])


def std_of(demos) -> float:
    return float(np.std([tr.ret for ds in demos.values() for tr in ds.trajectories]))


def test_ral_is_id_feas_times_its_optimality(demos):
    idf = baseline_weights("id_feas", SETTING, demos, CFG, seed=0)
    ral = baseline_weights("ral", SETTING, demos, CFG, seed=0)
    opt = optimality(demos, CFG, idf)
    for n in demos:
        assert np.allclose(ral[n], idf[n] * opt[n])
    assert {n: float(w.mean()) for n, w in idf.items()}["fast"] < 0.5


def test_gail_is_uniform_and_oracle_and_its_complement_follow_the_labels(demos):
    gail = baseline_weights("gail", SETTING, demos)
    oracle = baseline_weights("oracle", SETTING, demos)
    infeasible = baseline_weights("infeasible", SETTING, demos)
    assert all(np.all(w == 1.0) for w in gail.values())
    assert {n: float(w.mean()) for n, w in oracle.items()} == {"rotated": 1.0, "weak": 1.0, "fast": 0.0, "ghost": 0.0}
    for n, w in infeasible.items():
        assert np.array_equal(w, 1.0 - oracle[n]) and w.shape == (len(demos[n]),), n
    with pytest.raises(ValueError, match="baselines: gail, oracle, infeasible, id_feas, ral"):
        baseline_weights("ours", SETTING, demos)


def test_horizon_reference_replays_in_pieces_as_long_as_the_references(demos, inverse_model):
    """'reference': the replay restarts from the demonstration's own state every segment_steps
    steps, so the error of each piece is that of a replay as long as a reference trajectory; its
    first piece is the first segment_steps steps replayed in one go. 'full' drifts on from its
    first state."""
    ds = demos["ghost"]
    L = CFG.segment_steps
    assert min(len(tr) for tr in ds.trajectories) > 2 * L
    matched, full = (CFG.model_copy(update={"horizon": h}) for h in ("reference", "full"))
    assert (
        matched.replay_steps(50) == full.replay_steps(50) == 50
        and CFG.model_copy(update={"horizon": L}).replay_steps(50) == L
    )
    one = DemonstrationSet(ds.setting, ds.demonstrator, ds.gym_id, ds.trajectories[:1])
    tr = one.trajectories[0]
    e_ref = tracking_errors(inverse_model, SETTING.imitator.make, one, matched)[0]
    # by hand: each piece from the demonstration's state, L steps of g's actions
    env = SETTING.imitator.make()
    env.reset(seed=0)
    total, obs = 0.0, None
    for t in range(len(tr)):
        if t % L == 0:
            obs = set_state(env, tr.states[t])
        a = np.clip(inverse_model.act(obs[None], tr.observations[t + 1][None] - obs[None])[0], -1, 1)
        obs, *_ = env.step(a.astype(env.action_space.dtype))
        total += float(np.linalg.norm(obs - tr.observations[t + 1]))
    assert e_ref == pytest.approx(total / len(tr), rel=1e-5)
    assert e_ref != pytest.approx(tracking_errors(inverse_model, SETTING.imitator.make, one, full)[0], rel=1e-3)
