"""Statistics for result tables that keep their stated coverage at the seed counts a benchmark runs (3 to 10).

- The mean over seeds: a Student-t interval, ``x̄ ± t_{n−1, 1−(1−c)/2} · s / √n``. Exact for normal data at any
  n ≥ 2; a percentile bootstrap of 3 values is [min, max] and covers about 75%. A quantity that cannot go below a
  known ``floor`` (a cost, a constraint, λ) has its interval cut at the floor: its mean lies at or above the floor,
  so the cut interval holds it whenever the whole one does (the same coverage, no bound outside the support).
- A difference of two means: Welch's interval and two-sided test (unequal variances, Welch-Satterthwaite degrees of
  freedom); Holm's adjustment when a verdict rests on several tests.
- A rate (e.g. the fraction of seeds that ended feasible): the exact Clopper-Pearson interval.

The vectorised forms (`mean_interval`, `welch`) are what the coverage simulations (`coverage_table`, run as
``python -m benchmark.stats``) and the scalar helpers share, so the simulated interval is the reported one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import warnings

import numpy as np
import scipy.special
import scipy.stats

COVERAGE_SEED = 0
COVERAGE_REPETITIONS = 200_000  # binomial standard error of a 95% coverage: 0.0005


@dataclasses.dataclass(frozen=True)
class Interval:
    """A point estimate with a two-sided confidence interval over ``n`` values (NaN bounds when n < 2)."""

    estimate: float
    low: float
    high: float
    confidence: float
    n: int

    def __str__(self) -> str:
        return f"{interval_text(self)} (n = {self.n})"


def interval_text(i: Interval, spec: str = ".4g", scale: float = 1.0, unit: str = "") -> str:
    """An interval as reports print it: ``mean [low, high]`` (values × ``scale``, formatted with ``spec``).

    With one value there is no interval (its bounds are NaN): ``mean (no interval)``; with none, ``—``. A NaN in a
    table would read as a failed computation rather than as a seed count too small to give a spread.
    """
    if not np.isfinite(i.estimate):  # no finite value (n = 0)
        return "—"
    point = f"{scale * i.estimate:{spec}}{unit}"
    if not (np.isfinite(i.low) and np.isfinite(i.high)):
        return f"{point} (no interval)"
    return f"{point} [{scale * i.low:{spec}}, {scale * i.high:{spec}}]"


def mean_interval(
    samples, confidence: float = 0.95, axis: int = -1, floor: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Student-t interval of the mean along ``axis``, vectorised: ``(mean, low, high)``.

    NaN entries are left out (n counts the finite values along the axis). With fewer than two values the bounds are
    NaN: one value says nothing about the spread. Values without spread give the point as both bounds. ``floor`` is
    the lower end of the quantity's support (0 for a cost): the lower bound is raised to it, which loses no coverage,
    because a mean of values at or above the floor is itself at or above it.
    """
    x = np.asarray(samples, dtype=np.float64)
    n = np.sum(np.isfinite(x), axis=axis)
    with quiet():
        mean = np.nanmean(x, axis=axis)
        sd = np.nanstd(x, axis=axis, ddof=1)
        half = scipy.special.stdtrit(n - 1, 0.5 + confidence / 2) * sd / np.sqrt(n)
    half = np.where(n >= 2, half, np.nan)
    low = mean - half
    if floor is not None:
        if np.any(x < floor):
            raise ValueError(f"a value below the floor {floor:g} (min {np.nanmin(x):g}): not the support's floor")
        low = np.maximum(low, floor)  # NaN (fewer than two values) stays NaN
    return mean, low, mean + half


def mean_ci(values, confidence: float = 0.95, floor: float | None = None) -> Interval:
    """Student-t interval of the mean of ``values`` (`mean_interval`, cut at ``floor``); NaNs are left out, of n too."""
    x = np.asarray(values, dtype=np.float64)
    mean, low, high = mean_interval(x, confidence, floor=floor)
    return Interval(float(mean), float(low), float(high), confidence, int(np.isfinite(x).sum()))


@dataclasses.dataclass(frozen=True)
class Welch:
    """Vectorised result of `welch`: the difference ``mean(new) − mean(base)``, its interval and the p-value."""

    estimate: np.ndarray
    low: np.ndarray
    high: np.ndarray
    p_value: np.ndarray
    zero_spread: np.ndarray  # both samples without spread: no test is possible, p and bounds are NaN


def welch(base, new, confidence: float = 0.95, axis: int = -1) -> Welch:
    """Welch's interval and two-sided test for ``mean(new) − mean(base)`` along ``axis``, vectorised.

    ``t = (ȳ − x̄) / √(s_x²/n_x + s_y²/n_y)`` with Welch-Satterthwaite degrees of freedom. Each sample needs two
    values; when neither has any spread the difference is exact or meaningless but never "significant": p and the
    bounds are NaN and ``zero_spread`` says why. One sample without spread is fine (the other carries the variance).
    """
    x = np.asarray(base, dtype=np.float64)
    y = np.asarray(new, dtype=np.float64)
    nx, ny = x.shape[axis], y.shape[axis]
    estimate = y.mean(axis=axis) - x.mean(axis=axis)
    with quiet():
        vx = x.var(axis=axis, ddof=1) / nx  # NaN for a single value
        vy = y.var(axis=axis, ddof=1) / ny
        se2 = vx + vy
        zero = se2 == 0
        df = se2**2 / (vx**2 / (nx - 1) + vy**2 / (ny - 1))
        se = np.sqrt(np.where(zero, np.nan, se2))
        # scipy.special's Student-t functions: the same values as scipy.stats.t, without its per-call overhead.
        half = scipy.special.stdtrit(df, 0.5 + confidence / 2) * se
        p = 2 * scipy.special.stdtr(df, -np.abs(estimate) / se)
    return Welch(estimate, estimate - half, estimate + half, p, zero)


@dataclasses.dataclass(frozen=True)
class Difference:
    """``mean(new) − mean(base)`` with Welch's interval and two-sided p-value (NaN when no test is possible)."""

    interval: Interval
    p_value: float
    n_base: int
    n_new: int
    zero_spread: bool = False  # neither sample has any spread: an exact tie or a difference no test can judge


def mean_difference(base, new, confidence: float = 0.95) -> Difference:
    """Compare two independent samples (e.g. the seeds of a method in two result sets) with `welch`."""
    x = np.asarray(base, dtype=np.float64)
    y = np.asarray(new, dtype=np.float64)
    if x.size == 0 or y.size == 0:
        nan = float("nan")
        return Difference(Interval(nan, nan, nan, confidence, 0), nan, x.size, y.size)
    w = welch(x, y, confidence)
    interval = Interval(float(w.estimate), float(w.low), float(w.high), confidence, x.size + y.size)
    return Difference(interval, float(w.p_value), x.size, y.size, bool(w.zero_spread))


def binomial_ci(successes: int, trials: int, confidence: float = 0.95) -> Interval:
    """Exact (Clopper-Pearson) interval of a rate, e.g. the fraction of seeds that ended feasible."""
    return _clopper_pearson(int(successes), int(trials), float(confidence))


@functools.lru_cache(maxsize=1024)
def _clopper_pearson(successes: int, trials: int, confidence: float) -> Interval:
    # Cached: a report asks for the same few (k, n) hundreds of times, and each exact interval is a root search.
    if trials == 0:
        nan = float("nan")
        return Interval(nan, nan, nan, confidence, 0)
    ci = scipy.stats.binomtest(successes, trials).proportion_ci(confidence_level=confidence, method="exact")
    return Interval(successes / trials, float(ci.low), float(ci.high), confidence, trials)


def holm(p_values) -> np.ndarray:
    """Holm-Bonferroni adjusted p-values (family-wise error control over many comparisons); NaN stays NaN."""
    p = np.asarray(p_values, dtype=np.float64)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    order = ok[np.argsort(p[ok], kind="stable")]
    m = order.size
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out


# ------------------------------------------------------------------------------------------- coverage by simulation


def mean_coverage(draw, truth: float, n: int, repetitions: int = COVERAGE_REPETITIONS, seed: int = COVERAGE_SEED):
    """Fraction of `mean_interval` 95% intervals over ``n`` values that contain ``truth``.

    ``draw(rng, shape)`` returns samples of the distribution whose mean is ``truth``.
    """
    _, low, high = mean_interval(draw(np.random.default_rng(seed), (repetitions, n)))
    return float(np.mean((low <= truth) & (truth <= high)))


def difference_coverage(
    sd_base: float, sd_new: float, n: int, repetitions: int = COVERAGE_REPETITIONS, seed: int = COVERAGE_SEED
) -> float:
    """Fraction of `welch` 95% intervals over ``n`` + ``n`` normal values that contain the true difference (0.5)."""
    rng = np.random.default_rng(seed)
    w = welch(rng.normal(0.0, sd_base, (repetitions, n)), rng.normal(0.5, sd_new, (repetitions, n)))
    return float(np.mean((w.low <= 0.5) & (0.5 <= w.high)))


def _normal(rng, shape):
    return rng.normal(3.0, 2.0, shape)


def _lognormal(rng, shape):
    return rng.lognormal(0.0, 1.0, shape)


LOGNORMAL_MEAN = float(np.exp(0.5))  # of log-normal(0, 1)


def coverage_table(seeds=(3, 5, 10), repetitions: int = COVERAGE_REPETITIONS) -> list[str]:
    """The simulated coverage of the report's 95% intervals at small n, as a Markdown table.

    ``make readme`` writes it into docs/statistics.md.
    """
    lines = [
        "| seeds n | mean, normal | mean, log-normal (σ = 1) | difference (Welch), equal sd | difference, sd 1 vs 3 |",
        "|---|---|---|---|---|",
    ]
    for n in seeds:
        cells = [
            mean_coverage(_normal, 3.0, n, repetitions),
            mean_coverage(_lognormal, LOGNORMAL_MEAN, n, repetitions),
            difference_coverage(1.0, 1.0, n, repetitions),
            difference_coverage(1.0, 3.0, n, repetitions),
        ]
        lines.append(f"| {n} | " + " | ".join(f"{c:.3f}" for c in cells) + " |")
    return lines


@contextlib.contextmanager
def quiet():
    """Silence numpy's warnings on all-NaN slices and zero degrees of freedom: they give NaN, as intended."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


if __name__ == "__main__":
    print("\n".join(coverage_table()))
