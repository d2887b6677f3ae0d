"""Small, honest statistics for result tables: bootstrap confidence intervals and exact binomial intervals."""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.stats

BOOTSTRAP_SEED = 0  # fixed, so a regenerated table is byte-for-byte the same


@dataclasses.dataclass(frozen=True)
class Interval:
    """A point estimate with a two-sided confidence interval."""

    estimate: float
    low: float
    high: float
    confidence: float

    def __str__(self) -> str:
        return f"{self.estimate:.4g} [{self.low:.4g}, {self.high:.4g}]"


def bootstrap_mean_ci(
    values, confidence: float = 0.95, resamples: int = 10_000, seed: int = BOOTSTRAP_SEED, strata=None
) -> Interval:
    """Percentile bootstrap CI of the mean (``scipy.stats.bootstrap``), stratified when ``strata`` is given.

    With strata (e.g. the task of each value), each resample draws within every stratum separately and the statistic
    is the mean of the per-stratum means, as rliable's stratified bootstrap does. With one value the interval is the
    point itself (a bootstrap cannot say more); with none it is NaN.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        nan = float("nan")
        return Interval(nan, nan, nan, confidence)
    if strata is None:
        point = float(values.mean())
        if values.size == 1 or np.all(values == values[0]):
            return Interval(point, point, point, confidence)
        res = scipy.stats.bootstrap(
            (values,),
            np.mean,
            confidence_level=confidence,
            n_resamples=resamples,
            method="percentile",
            random_state=np.random.default_rng(seed),
        )
        return Interval(point, float(res.confidence_interval.low), float(res.confidence_interval.high), confidence)
    strata = np.asarray(strata)
    groups = [values[strata == s] for s in np.unique(strata)]
    point = float(np.mean([g.mean() for g in groups]))
    rng = np.random.default_rng(seed)
    means = np.mean([g[rng.integers(0, g.size, (resamples, g.size))].mean(axis=1) for g in groups], axis=0)
    alpha = (1.0 - confidence) / 2
    return Interval(point, float(np.quantile(means, alpha)), float(np.quantile(means, 1 - alpha)), confidence)


def binomial_ci(successes: int, trials: int, confidence: float = 0.95) -> Interval:
    """Exact (Clopper-Pearson) interval of a rate, e.g. the fraction of seeds that ended feasible."""
    if trials == 0:
        nan = float("nan")
        return Interval(nan, nan, nan, confidence)
    ci = scipy.stats.binomtest(int(successes), int(trials)).proportion_ci(confidence_level=confidence, method="exact")
    return Interval(successes / trials, float(ci.low), float(ci.high), confidence)
