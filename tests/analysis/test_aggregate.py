"""Seed averages and standard errors against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pdrl.analysis.aggregate import (
    EVAL_METRIC,
    final_performance,
    learning_curves,
    mean_and_se,
    trailing_average,
)
from pdrl.analysis.runs import load_sweep

# Three seeds, four episodes. Hand computation per episode (s = sample std, se = s / sqrt(3)):
#   ep1: -1, -2, -3      mean -2    s = sqrt((1 + 0 + 1) / 2) = 1            se = 1/sqrt(3)
#   ep2: -0.5, -0.5, -0.5 mean -0.5 s = 0                                   se = 0
#   ep3: 0, -3, -6       mean -3    s = sqrt((9 + 0 + 9) / 2) = 3            se = 3/sqrt(3)
#   ep4: -1, -1, -4      mean -2    s = sqrt((1 + 1 + 4) / 2) = sqrt(3)      se = 1
SEEDS = {0: [-1.0, -0.5, 0.0, -1.0], 1: [-2.0, -0.5, -3.0, -1.0], 2: [-3.0, -0.5, -6.0, -4.0]}
HAND_MEAN = [-2.0, -0.5, -3.0, -2.0]
HAND_SE = [1 / math.sqrt(3), 0.0, 3 / math.sqrt(3), 1.0]


@pytest.fixture
def sweep(tmp_path, make_run):
    for seed, rewards in SEEDS.items():
        make_run("heat_invader", 25, "ddpg_ad", seed, rewards)
    make_run("heat_invader", 25, "ddpg", 0, [-0.7, -0.6, -0.5, -0.4])  # one seed only
    return load_sweep(tmp_path)


def test_curve_mean_and_standard_error_match_hand_computation(sweep):
    curves = learning_curves(sweep.usable())
    assert list(curves) == [("heat_invader", 25, "ddpg"), ("heat_invader", 25, "ddpg_ad")]
    c = curves[("heat_invader", 25, "ddpg_ad")]
    np.testing.assert_array_equal(c.episodes, [1, 2, 3, 4])
    np.testing.assert_allclose(c.mean, HAND_MEAN, rtol=1e-12)
    np.testing.assert_allclose(c.se, HAND_SE, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(c.n, [3, 3, 3, 3])
    assert c.seeds == (0, 1, 2)


def test_single_seed_has_undefined_standard_error(sweep):
    c = learning_curves(sweep.usable())[("heat_invader", 25, "ddpg")]
    np.testing.assert_allclose(c.mean, [-0.7, -0.6, -0.5, -0.4])
    assert np.isnan(c.se).all() and (c.n == 1).all()


def test_final_performance_matches_hand_computation(sweep):
    rows = {r.algo: r for r in final_performance(sweep.usable(), last=2)}
    # per-seed means over episodes 3-4: -0.5, -2, -5  -> mean -2.5
    # s = sqrt((4 + 0.25 + 6.25) / 2) = sqrt(5.25), se = sqrt(5.25 / 3) = sqrt(1.75)
    ad = rows["ddpg_ad"]
    assert (ad.first_episode, ad.last_episode, ad.n_seeds, ad.seeds) == (3, 4, 3, (0, 1, 2))
    assert ad.mean == pytest.approx(-2.5, rel=1e-12)
    assert ad.se == pytest.approx(math.sqrt(1.75), rel=1e-12)
    single = rows["ddpg"]
    assert single.n_seeds == 1 and single.mean == pytest.approx(-0.45) and math.isnan(single.se)


def test_window_longer_than_the_runs_uses_every_episode(sweep):
    rows = {r.algo: r for r in final_performance(sweep.usable(), last=20)}
    assert (rows["ddpg_ad"].first_episode, rows["ddpg_ad"].last_episode) == (1, 4)
    assert rows["ddpg_ad"].mean == pytest.approx(np.mean(HAND_MEAN))


def test_unfinished_seed_counts_per_episode_but_not_in_the_final_window(tmp_path, make_run):
    make_run("pde_model", 36, "ddpg", 0, [-1.0, -1.0, -1.0])
    make_run("pde_model", 36, "ddpg", 1, [-3.0, -3.0, -3.0])
    make_run("pde_model", 36, "ddpg", 2, [-5.0], state="running", total=3)
    runs = load_sweep(tmp_path).usable(include_incomplete=True)
    (c,) = learning_curves(runs).values()
    np.testing.assert_array_equal(c.n, [3, 2, 2])
    np.testing.assert_allclose(c.mean, [-3.0, -2.0, -2.0])
    np.testing.assert_allclose(c.se, [2 / math.sqrt(3), 1.0, 1.0])  # s = 2 and s = sqrt(2)
    (row,) = final_performance(runs, last=2)
    assert row.seeds == (0, 1) and row.mean == pytest.approx(-2.0) and row.se == pytest.approx(1.0)


def test_mean_and_se_ignores_nan_and_checks_shape():
    mean, se, n = mean_and_se(np.array([[1.0, np.nan, np.nan], [3.0, 4.0, np.nan]]))
    np.testing.assert_allclose(mean[:2], [2.0, 4.0])
    assert np.isnan(mean[2]) and np.isnan(se[1:]).all()
    assert se[0] == pytest.approx(1.0)  # s = sqrt(2), se = sqrt(2) / sqrt(2)
    np.testing.assert_array_equal(n, [2, 1, 0])
    with pytest.raises(ValueError, match="2-D"):
        mean_and_se(np.zeros(3))


@pytest.mark.parametrize("last", [0, -1, 2.5, True])
def test_final_window_must_be_a_positive_int(sweep, last):
    with pytest.raises(ValueError, match=rf"^last={last!r} is invalid: must be an integer >= 1"):
        final_performance(sweep.usable(), last=last)


def test_trailing_average_matches_hand_computation():
    values = np.array([[1.0, 2.0, 6.0, 4.0, np.nan], [0.0, -3.0, 3.0, np.nan, np.nan]])
    # window 3: mean of the last up to 3 values; NaN (a shorter seed's padding) stays NaN
    hand = [[1.0, 1.5, 3.0, 4.0, np.nan], [0.0, -1.5, 0.0, np.nan, np.nan]]
    np.testing.assert_allclose(trailing_average(values, 3), hand, rtol=1e-12)
    np.testing.assert_array_equal(trailing_average(values, 1), values)
    np.testing.assert_allclose(trailing_average(values[0, :3], 10), [1.0, 1.5, 3.0])


def test_smoothing_is_applied_per_seed_before_the_seed_average(sweep):
    c = learning_curves(sweep.usable(), smooth=2)[("heat_invader", 25, "ddpg_ad")]
    # trailing average over 2 episodes of each seed of SEEDS:
    #   seed 0: -1, -0.75, -0.25, -0.5;  seed 1: -2, -1.25, -1.75, -2;  seed 2: -3, -1.75, -3.25, -5
    # ep2: s = 0.5, ep3: s = 1.5, ep4: mean -2.5, s = sqrt((4 + 0.25 + 6.25) / 2) = sqrt(5.25)
    # (smoothing the seed-averaged curve and its s.e. instead: same mean, se[3] = (sqrt(3) + 1) / 2)
    assert (c.smooth, c.metric) == (2, "mean_reward")
    np.testing.assert_allclose(c.mean, [-2.0, -1.25, -1.75, -2.5], rtol=1e-12)
    root3 = math.sqrt(3)
    np.testing.assert_allclose(c.se, [1 / root3, 0.5 / root3, 1.5 / root3, math.sqrt(1.75)])


@pytest.mark.parametrize("smooth", [0, -3, 1.5, True])
def test_smoothing_window_must_be_a_positive_int(sweep, smooth):
    with pytest.raises(
        ValueError, match=rf"^smooth={smooth!r} is invalid: must be an integer >= 1"
    ):
        learning_curves(sweep.usable(), smooth=smooth)
    with pytest.raises(ValueError, match=r"^window=.* is invalid: must be an integer >= 1"):
        trailing_average(np.zeros((1, 3)), smooth)


def test_eval_curve_and_final_window_use_only_evaluated_episodes(tmp_path, make_run):
    evals = {0: {3: -1.0, 6: -0.5, 9: -0.2}, 1: {3: -3.0, 6: -1.5, 9: -0.4}}
    for seed, ev in evals.items():
        make_run("pde_model", 4, "ddpg", seed, [-1.0] * 9, evals=ev)
    make_run("pde_model", 4, "ddpg", 2, [-1.0] * 7, evals={3: -2.0, 6: -1.0}, state="running")
    runs = load_sweep(tmp_path).usable(include_incomplete=True)
    (c,) = learning_curves(runs, EVAL_METRIC).values()
    np.testing.assert_array_equal(c.episodes, [3, 6, 9])
    np.testing.assert_array_equal(c.n, [3, 3, 2])
    np.testing.assert_allclose(c.mean, [-2.0, -1.0, -0.3])
    np.testing.assert_allclose(c.se, [1 / math.sqrt(3), 0.5 / math.sqrt(3), 0.1])
    # last 2 evaluations (episodes 6 and 9): seed 2 lacks episode 9 and is left out;
    # seed means -0.35 and -0.95 -> mean -0.65, s = sqrt(0.18), se = 0.3
    (row,) = final_performance(runs, last=2, column=EVAL_METRIC)
    assert (row.first_episode, row.last_episode, row.seeds, row.metric) == (
        6,
        9,
        (0, 1),
        EVAL_METRIC,
    )
    assert row.mean == pytest.approx(-0.65) and row.se == pytest.approx(0.3)
