"""Confidence intervals and paired tests on cases with known answers."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajtrack.statistics import mean_ci, paired, rate_ci, rate_upper


def test_clopper_pearson_zero_in_n_is_the_rule_of_three_bound():
    """0 events in n runs: the two-sided 95 % interval ends at 1 − 0.025^(1/n); the one-sided
    95 % upper bound is 1 − 0.05^(1/n) (≈ 3/n, the rule of three)."""
    for n in (10, 200, 1000):
        ci = rate_ci(0, n)
        assert ci.estimate == 0.0 and ci.low == 0.0
        assert ci.high == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-9)
        assert rate_upper(0, n) == pytest.approx(1 - 0.05 ** (1 / n), rel=1e-9)
    assert rate_upper(0, 1000) < 0.003 < rate_ci(0, 1000).high
    assert rate_upper(3, 1000) > rate_upper(0, 1000)


def test_clopper_pearson_known_values():
    ci = rate_ci(5, 20)  # textbook: 95 % exact interval for 5/20 is (0.0866, 0.4910)
    assert ci.estimate == 0.25
    assert ci.low == pytest.approx(0.0866, abs=1e-4) and ci.high == pytest.approx(0.4910, abs=1e-4)
    full = rate_ci(20, 20)
    assert full.high == 1.0 and full.low == pytest.approx(0.025 ** (1 / 20), rel=1e-9)


@pytest.mark.parametrize("k, n", [(-1, 10), (11, 10), (0, 0)])
def test_rate_ci_refuses_impossible_counts(k, n):
    with pytest.raises(ValueError):
        rate_ci(k, n)


def test_mean_ci_covers_a_known_normal_mean():
    """Normal samples: the bootstrap interval is close to the t interval."""
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 2.0, size=400)
    ci = mean_ci(x)
    half = 1.96 * x.std(ddof=1) / math.sqrt(x.size)
    assert ci.estimate == pytest.approx(x.mean())
    assert ci.low < 3.0 < ci.high
    assert ci.high - ci.low == pytest.approx(2 * half, rel=0.15)


def test_mean_ci_is_reproducible_and_degenerate_for_constants():
    x = np.arange(10.0)
    assert mean_ci(x) == mean_ci(x)
    c = mean_ci(np.full(7, 2.5))
    assert (c.estimate, c.low, c.high) == (2.5, 2.5, 2.5)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-100, 100), min_size=2, max_size=50))
def test_mean_ci_contains_the_mean(values):
    ci = mean_ci(np.array(values))
    assert ci.low - 1e-9 <= ci.estimate <= ci.high + 1e-9


def test_paired_detects_a_shift_and_not_its_absence():
    rng = np.random.default_rng(1)
    base = rng.normal(20.0, 1.0, size=200)
    shifted = base + 0.3 + rng.normal(0, 0.1, size=200)
    p = paired(shifted, base)
    assert p.n == 200 and p.p_value < 1e-6
    assert p.difference.low < 0.3 < p.difference.high and p.difference.low > 0
    same = paired(base, base)
    assert same.p_value == 1.0 and same.difference.estimate == 0.0
    with pytest.raises(ValueError, match="length"):
        paired(base, base[:-1])
