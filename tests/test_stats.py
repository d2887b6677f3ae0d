"""Statistics on synthetic data with known answers, and their coverage simulated at the seed counts we run."""

import numpy as np
import pytest
import scipy.stats

from benchmark import stats
from benchmark.stats import binomial_ci, holm, mean_ci, mean_difference


def test_clopper_pearson_known_values():
    # Textbook values: 0/10 → [0, 0.3085]; 5/10 → [0.1871, 0.8129]; 10/10 → [0.6915, 1].
    ci = binomial_ci(0, 10)
    assert ci.estimate == 0 and ci.low == 0 and ci.high == pytest.approx(0.30850, abs=1e-5)
    ci = binomial_ci(5, 10)
    assert (ci.low, ci.high) == (pytest.approx(0.18709, abs=1e-5), pytest.approx(0.81291, abs=1e-5))
    ci = binomial_ci(10, 10)
    assert ci.low == pytest.approx(0.69150, abs=1e-5) and ci.high == 1 and ci.n == 10


def test_t_interval_by_hand():
    # [1, 2, 4, 8]: mean 3.75, s² = (7.5625 + 3.0625 + 0.0625 + 18.0625) / 3 = 9.5833; t(3, 0.975) = 3.18245.
    ci = mean_ci([1.0, 2.0, 4.0, 8.0])
    half = 3.182446 * np.sqrt(9.583333 / 4)
    assert (ci.estimate, ci.n) == (3.75, 4)
    assert (ci.low, ci.high) == (pytest.approx(3.75 - half, rel=1e-6), pytest.approx(3.75 + half, rel=1e-6))
    # Three seeds: the interval is far wider than [min, max], which is what a percentile bootstrap returns.
    three = mean_ci([1.0, 2.0, 3.0])
    assert three.low < 1.0 and three.high > 3.0


def test_t_interval_degenerate_input_and_nan():
    one = mean_ci([2.5])
    assert one.estimate == 2.5 and np.isnan(one.low) and np.isnan(one.high) and one.n == 1  # no spread to measure
    assert np.isnan(mean_ci([]).estimate)
    flat = mean_ci([0.3, 0.3, 0.3])
    assert flat.low == flat.high == pytest.approx(0.3)
    # NaN entries are left out and n counts the rest (curve points where a seed finished no episode).
    assert mean_ci([1.0, np.nan, 3.0]) == mean_ci([1.0, 3.0])
    mean, low, high = stats.mean_interval(np.array([[1.0, 1.0], [3.0, np.nan]]), axis=0)
    assert mean.tolist() == [2.0, 1.0] and np.isfinite(low[0]) and np.isnan(low[1]) and np.isnan(high[1])


def test_a_floored_interval_is_cut_at_the_support_and_covers_whenever_the_whole_one_does():
    # [0, 0, 0, 3]: mean 0.75, s = 1.5, half = t(3, 0.975) · 1.5 / 2 = 2.38683: [-1.63683, 3.13683] cut to [0, 3.13683].
    whole, cut = mean_ci([0.0, 0.0, 0.0, 3.0]), mean_ci([0.0, 0.0, 0.0, 3.0], floor=0.0)
    assert whole.low == pytest.approx(0.75 - 2.38683, rel=1e-5) and cut.low == 0.0 and cut.high == whole.high
    assert mean_ci([10.0, 11.0, 12.0], floor=0.0) == mean_ci([10.0, 11.0, 12.0])  # a bound above it: left alone
    assert np.isnan(mean_ci([2.5], floor=0.0).low)  # one value: still no interval
    with pytest.raises(ValueError, match="below the floor 0"):
        mean_ci([-0.5, 1.0], floor=0.0)
    # Coverage of a mean at the floor's edge (exponential costs with mean 0.1, n = 3): cutting loses no coverage.
    x = np.random.default_rng(0).exponential(0.1, size=(20_000, 3))
    _, low, high = stats.mean_interval(x, axis=1)
    _, low0, high0 = stats.mean_interval(x, axis=1, floor=0.0)
    assert (low0 >= 0).all() and (low < 0).any()
    assert np.array_equal((low <= 0.1) & (0.1 <= high), (low0 <= 0.1) & (0.1 <= high0))


def test_interval_text_says_when_there_is_no_interval_instead_of_printing_nan():
    assert stats.interval_text(mean_ci([1.0, 2.0, 4.0, 8.0]), ".3g") == "3.75 [-1.18, 8.68]"
    assert stats.interval_text(mean_ci([0.25, 0.75]), ".2f", 100.0, "%") == "50.00% [-267.66, 367.66]"
    assert stats.interval_text(mean_ci([6.931])) == "6.931 (no interval)"  # one seed: a point, no spread
    assert stats.interval_text(mean_ci([np.nan, np.nan])) == "—"  # no finite value at all
    assert str(mean_ci([2.5])) == "2.5 (no interval) (n = 1)"


@pytest.mark.parametrize("n", [3, 5, 10])
def test_t_interval_covers_95_percent_on_normal_data(n):
    # 200,000 repetitions: the binomial standard error of a 95% coverage is 0.0005, so [0.94, 0.96] is ±20 of them;
    # a percentile bootstrap (0.79 at n = 3, 0.90 at n = 10) could not pass. The generator is seeded: deterministic.
    coverage = stats.mean_coverage(lambda rng, shape: rng.normal(3.0, 2.0, shape), 3.0, n)
    assert 0.94 <= coverage <= 0.96


@pytest.mark.parametrize("n", [3, 5, 10])
def test_welch_interval_covers_95_percent_on_normal_data(n):
    unequal = stats.difference_coverage(1.0, 3.0, n)
    assert 0.94 <= unequal <= 0.96
    equal = stats.difference_coverage(1.0, 1.0, n)
    # With equal spreads Welch's degrees of freedom come out low and the interval errs wide: 0.966 at 3 + 3 seeds.
    assert 0.94 <= equal <= (0.97 if n == 3 else 0.96)


def test_welch_p_value_and_interval_by_hand():
    base, new = [1.0, 2.0, 3.0], [4.0, 5.0, 6.0, 7.0]
    # Welch: t = (5.5 − 2) / sqrt(1/3 + (5/3)/4), df by Welch-Satterthwaite; p from the t distribution.
    va, vb = 1.0 / 3, (5.0 / 3) / 4
    t = 3.5 / np.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / 2 + vb**2 / 3)
    d = mean_difference(base, new)
    assert d.interval.estimate == pytest.approx(3.5)
    assert d.p_value == pytest.approx(2 * scipy.stats.t.sf(t, df))
    assert d.p_value == pytest.approx(scipy.stats.ttest_ind(new, base, equal_var=False).pvalue)
    half = scipy.stats.t.ppf(0.975, df) * np.sqrt(va + vb)
    assert (d.interval.low, d.interval.high) == (pytest.approx(3.5 - half), pytest.approx(3.5 + half))
    assert not d.zero_spread


def test_zero_spread_is_never_significant():
    tie = mean_difference([1.0, 1.0], [1.0, 1.0])
    assert tie.zero_spread and tie.interval.estimate == 0 and np.isnan(tie.p_value)
    tiny = mean_difference([1.0, 1.0, 1.0], [1.0 + 1e-12] * 3)  # no spread on either side: nothing to test against
    assert tiny.zero_spread and tiny.interval.estimate > 0 and np.isnan(tiny.p_value)
    # One side without spread is an ordinary test: the other side's variance, n − 1 degrees of freedom.
    one = mean_difference([1.0, 1.0, 1.0], [1.0, 2.0, 3.0])
    assert not one.zero_spread and one.p_value == pytest.approx(2 * scipy.stats.t.sf(1.0 / np.sqrt(1 / 3), 2))
    assert np.isnan(mean_difference([1.0], [1.0, 2.0]).p_value)  # a single value has no variance


def test_holm_by_hand():
    # Sorted 0.01, 0.03, 0.04 → 3·0.01 = 0.03, 2·0.03 = 0.06, max(0.06, 1·0.04) = 0.06.
    np.testing.assert_allclose(holm([0.01, 0.04, 0.03]), [0.03, 0.06, 0.06])
    out = holm([np.nan, 0.5])
    assert np.isnan(out[0]) and out[1] == 0.5
