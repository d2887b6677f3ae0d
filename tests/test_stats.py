"""Statistics on synthetic data with known answers."""

import numpy as np
import pytest

from benchmark.stats import binomial_ci, bootstrap_mean_ci


def test_clopper_pearson_known_values():
    # Textbook values: 0/10 → [0, 0.3085]; 5/10 → [0.1871, 0.8129]; 10/10 → [0.6915, 1].
    ci = binomial_ci(0, 10)
    assert ci.estimate == 0 and ci.low == 0 and ci.high == pytest.approx(0.30850, abs=1e-5)
    ci = binomial_ci(5, 10)
    assert (ci.low, ci.high) == (pytest.approx(0.18709, abs=1e-5), pytest.approx(0.81291, abs=1e-5))
    ci = binomial_ci(10, 10)
    assert ci.low == pytest.approx(0.69150, abs=1e-5) and ci.high == 1


def test_bootstrap_covers_a_known_mean_about_95_percent_of_the_time():
    rng = np.random.default_rng(1)
    hits = sum(
        (ci := bootstrap_mean_ci(rng.normal(3.0, 2.0, 30), resamples=2000, seed=i)).low <= 3.0 <= ci.high
        for i in range(300)
    )
    assert 0.90 <= hits / 300 <= 0.98  # percentile bootstrap at n = 30 covers slightly under 95%


def test_bootstrap_is_deterministic_and_handles_degenerate_input():
    x = [1.0, 2.0, 4.0, 8.0]
    assert bootstrap_mean_ci(x) == bootstrap_mean_ci(x)
    one = bootstrap_mean_ci([2.5])
    assert (one.estimate, one.low, one.high) == (2.5, 2.5, 2.5)
    assert np.isnan(bootstrap_mean_ci([]).estimate)


def test_stratified_bootstrap_weights_strata_equally():
    values = [0.0] * 10 + [10.0, 10.0]
    strata = ["a"] * 10 + ["b", "b"]
    ci = bootstrap_mean_ci(values, strata=strata)
    assert ci.estimate == pytest.approx(5.0)  # mean of the per-stratum means, not of the pooled values
    assert ci.low == ci.high == pytest.approx(5.0)  # no spread within either stratum
