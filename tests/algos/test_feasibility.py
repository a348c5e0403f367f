"""The maths of stage 1 as pure functions: distances, D, weights, p_w."""

from __future__ import annotations

import numpy as np
import pytest

from algos.distances import cosine, get_metric, l1, l2
from algos.feasibility import adaptive_sigma, discounted_distance, distance_weights, pair_probabilities


def test_distances_known_values():
    a, b = np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[3.0, 4.0], [0.0, 2.0]])
    assert np.allclose(l2(a, b), [5.0, np.sqrt(5)])
    assert np.allclose(l1(a, b), [7.0, 3.0])
    assert np.allclose(cosine(np.array([1.0, 0.0]), np.array([0.0, 3.0])), 1.0)
    assert np.allclose(cosine(np.array([1.0, 1.0]), np.array([2.0, 2.0])), 0.0)
    assert np.allclose(cosine(np.array([1.0, 0.0]), np.array([-1.0, 0.0])), 2.0)
    with pytest.raises(ValueError, match="unknown distance metric"):
        get_metric("l3")


def test_discounted_distance_weights_step_t_by_gamma_to_the_t_and_respects_mask():
    demo = np.zeros((1, 4, 1))
    roll = np.array([[[0.0], [1.0], [1.0], [1.0]]])
    assert discounted_distance(roll, demo, 0.5)[0] == pytest.approx(0.5 + 0.25 + 0.125)
    mask = np.array([[True, True, True, False]])
    assert discounted_distance(roll, demo, 0.5, mask=mask)[0] == pytest.approx(0.75)
    assert discounted_distance(roll, roll, 0.9)[0] == 0.0
    with pytest.raises(ValueError):
        discounted_distance(roll, demo, 1.5)


def test_c_makes_the_most_feasible_trajectory_weigh_one():
    d = np.array([3.0, 0.7, 9.0, 1.2])
    w = distance_weights(d, sigma=2.0)
    assert w[1] == pytest.approx(1.0)
    assert np.all(w <= 1.0)
    assert list(np.argsort(-w)) == list(np.argsort(d))  # lower distance, higher weight
    assert w[0] == pytest.approx(np.exp(-(3.0 - 0.7) / 2.0))


def test_larger_sigma_flattens_the_weights():
    d = np.array([0.0, 1.0, 4.0, 10.0])
    spreads = [np.std(distance_weights(d, s)) for s in (0.5, 2.0, 8.0, 64.0)]
    assert all(a > b for a, b in zip(spreads, spreads[1:]))
    assert np.allclose(distance_weights(d, 1e6), 1.0, atol=1e-4)
    for bad in (0.0, -1.0):
        with pytest.raises(ValueError, match="sigma"):
            distance_weights(d, bad)


def test_exponent_is_clipped_when_c_is_given():
    assert np.isfinite(distance_weights(np.array([0.0]), sigma=1e-3, c=-1e6)).all()


def test_adaptive_sigma_trims_by_value_and_the_index_rule_by_position():
    # -D of 10 trajectories in the demonstrators' order: the most and the least feasible sit in
    # the middle positions, so the two rules drop different trajectories
    d = np.array([3.0, 4.0, 0.0, 9.0, 1.0, 2.0, 5.0, 6.0, 7.0, 8.0])
    # sorted: -D in -9..0, the middle 80% drops -9 and 0
    assert adaptive_sigma(d) == pytest.approx(abs(np.mean(-np.arange(1.0, 9.0)) - 0.0) / 10)
    # index: positions 1..8, i.e. drops d[0] = 3 and d[9] = 8, keeps 0 and 9
    assert adaptive_sigma(d, order="index") == pytest.approx(abs(np.mean(-d[1:9]) - 0.0) / 10)
    assert adaptive_sigma(d) != pytest.approx(adaptive_sigma(d, order="index"))
    # sorted input: the rules agree
    s = np.sort(d)
    assert adaptive_sigma(s) == pytest.approx(adaptive_sigma(s, order="index"))
    assert adaptive_sigma(np.ones(5)) == 1.0
    # 48 trajectories (the robot arm's): the robot code keeps positions int(48 / 10) = 4 to
    # int(9 * 48 / 10) = 43, not a symmetric cut of 5 from each end
    r = np.random.default_rng(0).random(48)
    assert adaptive_sigma(r, order="index") == pytest.approx(abs(np.mean(-r[4:43]) - (-r).max()) / 10)
    with pytest.raises(ValueError, match="order"):
        adaptive_sigma(d, order="random")


def test_weights_use_the_sigma_rule_named_in_the_config():
    from algos.config import WeightConfig
    from algos.pipeline import demonstrator_weights

    scores = {"a": np.array([3.0, 4.0, 0.0, 9.0, 1.0]), "b": np.array([2.0, 5.0, 6.0, 7.0, 8.0])}
    all_d = np.concatenate([scores["a"], scores["b"]])
    for rule, order in (("adaptive", "sorted"), ("adaptive-index", "index")):
        w = demonstrator_weights(scores, WeightConfig(sigma=rule))
        expected = distance_weights(all_d, adaptive_sigma(all_d, order=order))
        np.testing.assert_allclose(np.concatenate([w["a"], w["b"]]), expected)
        # the order the demonstrators come in (a setting's: its feasible ones first) changes nothing
        swapped = demonstrator_weights({"b": scores["b"], "a": scores["a"]}, WeightConfig(sigma=rule))
        assert all(np.array_equal(swapped[n], w[n]) for n in w)


def test_pair_probabilities_copy_each_weight_onto_its_pairs():
    p = pair_probabilities(np.array([1.0, 0.5]), np.array([2, 4]))
    assert p.sum() == pytest.approx(1.0)
    assert np.allclose(p, np.array([1, 1, 0.5, 0.5, 0.5, 0.5]) / 4.0)
    with pytest.raises(ValueError):
        pair_probabilities(np.zeros(2), np.array([1, 1]))


def test_relative_distance_divides_out_how_far_a_demonstration_moves():
    """Two demonstrations tracked equally well for their length (D half of E) weigh the same with
    weights.distance 'relative', where raw D favours the one that moves less."""
    from algos.config import WeightConfig
    from algos.pipeline import demonstrator_weights

    scores = {"slow": np.array([1.0, 3.0]), "fast": np.array([2.0])}
    exc = {"slow": np.array([2.0, 3.0]), "fast": np.array([4.0])}
    raw = demonstrator_weights(scores, WeightConfig(sigma=1.0))
    rel = demonstrator_weights(scores, WeightConfig(sigma=1.0, distance="relative"), exc)
    assert raw["slow"][0] == 1.0 and raw["fast"][0] == pytest.approx(np.exp(-1.0))
    assert rel["slow"][0] == rel["fast"][0] == 1.0
    assert rel["slow"][1] == pytest.approx(np.exp(-0.5))  # D / E = 1 against the best 0.5
    with pytest.raises(ValueError, match="excursion"):
        demonstrator_weights(scores, WeightConfig(distance="relative"))


@pytest.mark.parametrize("rule", ["mass", "last"])
def test_a_short_demonstration_does_not_outrank_a_full_one_of_the_same_quality(rule):
    # two demonstrations tracked equally badly (distance 1 at every step after the start); the
    # second ended (fell) after 10 of the 60 transitions
    steps, gamma = 60, 0.95
    roll = np.zeros((2, steps + 1, 1))
    demo = np.ones((2, steps + 1, 1))
    roll[:, 0] = demo[:, 0]  # both start on s^d_0
    mask = np.ones((2, steps + 1), dtype=bool)
    mask[1, 11:] = False
    summed = discounted_distance(roll, demo, gamma, mask=mask)
    assert summed[1] < summed[0]  # the paper's sum: the short one looks more feasible
    fair = discounted_distance(roll, demo, gamma, mask=mask, unequal_lengths=rule, full_steps=steps)
    assert fair[0] == pytest.approx(summed[0])  # a full demonstration is unchanged
    # the same quality scores the same, however soon it ended
    assert fair[1] == pytest.approx(fair[0], rel=1e-9)
    for k in (1, 2, 5):
        cut = mask.copy()
        cut[1, k + 1 :] = False
        fair_k = discounted_distance(roll, demo, gamma, mask=cut, unequal_lengths=rule, full_steps=steps)
        assert fair_k[1] == pytest.approx(fair[0], rel=1e-9), k
    # a short demonstration tracked better than the full one still scores lower
    better = demo.copy()
    better[1, 1:] = 0.5
    assert discounted_distance(roll, better, gamma, mask=mask, unequal_lengths=rule, full_steps=steps)[1] < fair[0]


def test_unequal_length_rules_fill_the_missing_steps_as_documented():
    gamma = 0.5
    dist = np.array([[0.0, 2.0, 4.0, 0.0]])  # three states present, one missing
    roll, demo = np.zeros((1, 4, 1)), dist[..., None]
    mask = np.array([[True, True, True, False]])
    d = 2.0 * 0.5 + 4.0 * 0.25
    # mass: the discounted mean over the steps after the start (0.5 + 0.25 of them present) times
    # the full mass after the start (0.5 + 0.25 + 0.125)
    assert discounted_distance(roll, demo, gamma, mask=mask, unequal_lengths="mass")[0] == pytest.approx(
        d * 0.875 / 0.75
    )
    assert discounted_distance(roll, demo, gamma, mask=mask, unequal_lengths="last")[0] == pytest.approx(
        d + 4.0 * 0.125
    )
    with pytest.raises(ValueError, match="unequal_lengths"):
        discounted_distance(roll, demo, gamma, unequal_lengths="pad")


def test_the_control_position_counts_who_looks_more_feasible_than_the_imitator():
    from algos.feasibility import control_position

    w = {"a": np.array([0.9, 0.8]), "b": np.array([0.1, 0.2]), "me": np.array([0.5, 0.7])}
    assert control_position(w, "me") == (1, 0.5)  # a above it; 2 of 4 demonstrations above 0.6
    assert control_position({"b": w["b"], "me": w["me"]}, "me") == (0, 0.0)
    with pytest.raises(ValueError, match="demonstrators"):
        control_position({"me": w["me"]}, "me")


def test_the_rule_prefers_the_control_on_top_and_ties_keep_the_first_candidate():
    from algos.feasibility import choose_by_control

    def rows(label, ranks, shares):
        return [{"candidate": label, "control_rank": r, "control_share_above": s} for r, s in zip(ranks, shares)]

    both = rows("paper", [2, 1], [0.5, 0.4]) + rows("other", [0, 1], [0.1, 0.2])
    assert choose_by_control(both, ["paper", "other"]) == "other"
    tie = rows("paper", [0, 0], [0.1, 0.1]) + rows("other", [0, 0], [0.1, 0.1])
    assert choose_by_control(tie, ["paper", "other"]) == "paper"
    closer = rows("paper", [0, 0], [0.3, 0.3]) + rows("other", [0, 0], [0.1, 0.1])
    assert choose_by_control(closer, ["paper", "other"]) == "other"  # the share breaks a tied rank


def test_the_negative_controls_position_counts_who_looks_less_feasible_than_it():
    from algos.feasibility import negative_position

    d = {"a": np.array([1.0, 2.0]), "b": np.array([9.0, 11.0]), "fast": np.array([8.0, 9.5])}
    assert negative_position(d, "fast") == (1, 0.5)  # b's mean D is above it; 2 of 4 above D 8.75
    assert negative_position({"a": d["a"], "fast": d["fast"]}, "fast") == (0, 0.0)
    with pytest.raises(ValueError, match="demonstrators"):
        negative_position({"fast": d["fast"]}, "fast")


def test_consistency_breaks_a_tie_of_the_control_and_only_a_tie():
    from algos.feasibility import choose_by_control

    def rows(label, shares, consistency=None):
        out = [{"candidate": label, "control_rank": 0, "control_share_above": s} for s in shares]
        if consistency is not None:
            for r, c in zip(out, consistency):
                r["consistency"] = c
        return out

    tie = rows("paper", [0.0, 0.0], [0.2, 0.4]) + rows("other", [0.0, 0.0], [0.8, 0.6])
    assert choose_by_control(tie, ["paper", "other"]) == "other"
    # a lower share still wins over a higher consistency
    share = rows("paper", [0.0, 0.0], [0.2, 0.4]) + rows("other", [0.1, 0.1], [0.9, 0.9])
    assert choose_by_control(share, ["paper", "other"]) == "paper"
    # rows that do not record it (files of before) leave the tie to the first candidate
    old = rows("paper", [0.0, 0.0]) + rows("other", [0.0, 0.0], [0.8, 0.6])
    assert choose_by_control(old, ["paper", "other"]) == "paper"
    # shares that sum to one count of demonstrations tie, whatever their means' last bits: here
    # np.mean gives 0.04127272727272728 and ...27 for 227 of 1100 demonstrations over 5 seeds
    first, second = [k / 1100 for k in (51, 45, 50, 32, 49)], [k / 1100 for k in (19, 27, 47, 7, 127)]
    assert np.mean(first) != np.mean(second)
    exact = rows("paper", first, [0.99] * 5) + rows("other", second, [0.10] * 5)
    assert choose_by_control(exact, ["paper", "other"]) == "paper"


def test_consistency_is_high_when_each_demonstrator_scores_as_one_and_low_when_the_grouping_says_nothing():
    from algos.feasibility import demonstrator_consistency

    rng = np.random.default_rng(0)
    apart = {name: np.exp(mu + 0.05 * rng.standard_normal(20)) for name, mu in (("a", 0.0), ("b", 1.0), ("c", 2.5))}
    assert demonstrator_consistency(apart) > 0.95
    # the same scores shuffled across the demonstrators: the grouping no longer explains them
    pooled = rng.permutation(np.concatenate(list(apart.values())))
    mixed = {"a": pooled[:20], "b": pooled[20:40], "c": pooled[40:]}
    assert abs(demonstrator_consistency(mixed)) < 0.2
    # a common scale of D (another metric's units) changes nothing; unequal counts are allowed
    scaled = {n: 7.0 * d for n, d in apart.items()}
    assert demonstrator_consistency(scaled) == pytest.approx(demonstrator_consistency(apart))
    assert demonstrator_consistency({"a": apart["a"][:3], "b": apart["b"]}) > 0.95
    with pytest.raises(ValueError, match="two demonstrators"):
        demonstrator_consistency({"a": apart["a"]})
    with pytest.raises(ValueError, match="more than one"):
        demonstrator_consistency({"a": apart["a"][:1], "b": apart["b"][:1]})


def test_split_pooled_gives_each_demonstrator_its_own_values_back():
    from algos.feasibility import split_pooled

    out = split_pooled(np.arange(6.0), {"a": 2, "b": 0, "c": 4})
    assert [out["a"].tolist(), out["b"].tolist(), out["c"].tolist()] == [[0, 1], [], [2, 3, 4, 5]]
    with pytest.raises(ValueError, match="5 pooled values for 6"):
        split_pooled(np.arange(5.0), {"a": 2, "c": 4})


def test_no_demonstrator_takes_a_controls_name():
    """The positive control and its paced copy join a setting's demonstrators under these names:
    a demonstrator so named would be replaced by them without a word."""
    from algos.pipeline import CONTROL, PACED
    from envs import SETTINGS

    taken = {d.name for s in SETTINGS.values() for d in s.demonstrators}
    assert not taken & {CONTROL, PACED}


def test_nan_or_infinite_distances_and_negative_weights_are_refused_with_their_cause():
    from algos.feasibility import adaptive_sigma, distance_weights, pair_probabilities

    for d in ([1.0, 2.0, np.nan, 3.0], [1.0, np.inf]):
        with pytest.raises(ValueError, match="1 of .* distances D are NaN or infinite"):
            adaptive_sigma(np.array(d))
        with pytest.raises(ValueError, match="NaN or infinite"):
            distance_weights(np.array(d), 5.0)
    with pytest.raises(ValueError, match="no distances"):
        adaptive_sigma(np.array([]))
    with pytest.raises(ValueError, match="finite and non-negative"):
        pair_probabilities(np.array([1.0, -0.5]), np.array([1, 1]))
