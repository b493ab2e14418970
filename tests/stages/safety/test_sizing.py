"""Buffer sizing and the confidence of a violation rate, against known laws and scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from solver.stages.safety import clopper_pearson, runs_for_claim, size_buffer, tail_quantile, upper_bound


@pytest.mark.parametrize("k,n", [(0, 20), (1, 20), (3, 20), (20, 20), (5, 100), (0, 59)])
def test_the_interval_is_scipys_exact_binomial_interval(k, n):
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    assert clopper_pearson(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


@pytest.mark.parametrize("k,n", [(0, 20), (1, 20), (3, 20), (20, 20), (5, 100), (0, 59)])
def test_the_upper_bound_is_scipys_one_sided_exact_bound(k, n):
    ci = stats.binomtest(k, n, alternative="less").proportion_ci(confidence_level=0.95, method="exact")
    assert upper_bound(k, n) == pytest.approx(ci.high, abs=1e-12)



def test_the_upper_bound_of_no_runs_is_unknown_and_59_clean_runs_bound_five_percent():
    assert math.isnan(upper_bound(0, 0)) and upper_bound(0, 59) <= 0.05 < upper_bound(0, 58)


def test_a_claim_of_five_percent_needs_59_clean_runs():
    assert runs_for_claim(0.05) == 59
    # 59 clean runs bound the probability by 5 % one-sidedly at 95 %, 58 do not
    assert 1 - 0.05 ** (1 / 59) <= 0.05 < 1 - 0.05 ** (1 / 58)
    assert runs_for_claim(0.01) == math.ceil(math.log(0.05) / math.log(0.99))


def test_the_tail_quantile_of_gumbel_maxima_is_found_from_a_few_dozen_runs():
    # run maxima drawn from a known Gumbel law: the fitted 98.75 % quantile lands near the true
    # one, beyond the reach of the empirical quantile of 40 samples
    mu, beta, q = 0.3, 0.12, 0.9875
    truth = stats.gumbel_r.ppf(q, mu, beta)
    errors, empirical = [], []
    for seed in range(200):
        x = stats.gumbel_r.rvs(mu, beta, size=40, random_state=seed)
        errors.append(tail_quantile(x, q) - truth)
        empirical.append(np.percentile(x, 100 * q) - truth)
    errors, empirical = np.array(errors), np.array(empirical)
    # within 5 % of the 0.82 m quantile in the median (on the safe side: never below the
    # largest sample), and closer than the empirical quantile in its spread
    assert 0.0 <= np.median(errors) < 0.04
    assert np.percentile(np.abs(errors), 90) < np.percentile(np.abs(empirical), 90)


def test_maxima_of_gaussian_errors_are_sized_to_their_quantile():
    # the deficit of a run: the largest of 500 N(0, 0.2^2) errors (a drone's tracking error at
    # the instants it is tight); its exact law is Phi(x / 0.2)^500
    rng = np.random.default_rng(3)
    x = rng.normal(0.0, 0.2, size=(60, 500)).max(axis=1)
    q = 0.98
    exact = 0.2 * stats.norm.ppf(q ** (1 / 500))
    assert tail_quantile(x, q) == pytest.approx(exact, rel=0.08)


def test_degenerate_samples():
    assert tail_quantile(np.array([0.2, 0.2, 0.2]), 0.99) == pytest.approx(0.2)
    assert tail_quantile(np.array([0.1, 0.4]), 0.99) == pytest.approx(0.4)
    assert tail_quantile(np.array([-np.inf, -np.inf]), 0.99) == -math.inf


def test_a_buffer_never_shrinks_and_grows_after_a_breach():
    low = np.full(30, -1.0) + np.linspace(0, 0.01, 30)
    assert size_buffer(low, 0.0125, 0.0, False, 0.1) == 0.0  # nothing comes near: no buffer
    assert size_buffer(low, 0.0125, 0.5, False, 0.1) == 0.5  # never below the current one
    assert size_buffer(low, 0.0125, 0.5, True, 0.1) == pytest.approx(0.6)  # a breach: a step up
    high = stats.gumbel_r.rvs(0.4, 0.1, size=40, random_state=1)
    q = tail_quantile(high, 0.9875)
    got = size_buffer(high, 0.0125, 0.0, True, 0.1)
    assert q <= got < q + 0.01 and got == round(got, 2)  # the quantile, up to the next centimetre


def test_a_buffer_does_not_move_with_the_last_digits_of_the_deficits():
    high = stats.gumbel_r.rvs(0.4, 0.1, size=40, random_state=1)
    assert size_buffer(high, 0.0125, 0.0, True, 0.1) == size_buffer(high + 1e-10, 0.0125, 0.0, True, 0.1)
    assert size_buffer(np.array([0.3]), 0.0125, 0.3, False, 0.1) == 0.3  # a whole centimetre stays
