"""Statistics over seeds: confidence intervals for means and rates, paired comparisons.

Every interval is two-sided at ``level`` (default 95 %). Means get a bootstrap interval
(BCa, scipy.stats.bootstrap); the rate of a rare event (unsafe runs) gets the exact
Clopper–Pearson interval (scipy.stats.binomtest), and a claim of "0 in N" rests on the
one-sided exact upper bound (:func:`rate_upper`: 1 − 0.05^(1/N) for 0 in N at 95 %); two controllers on the same seeds are compared by the mean of their
paired differences (bootstrap interval) and the Wilcoxon signed-rank test.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats

LEVEL = 0.95
RESAMPLES = 2000
RANDOM_STATE = 0  # bootstrap resampling is seeded: a report is reproducible


@dataclass(frozen=True)
class Interval:
    """An estimate with its two-sided confidence interval [low, high] at ``level``."""

    estimate: float
    low: float
    high: float
    level: float = LEVEL

    def to_dict(self) -> dict[str, float]:
        return {"estimate": self.estimate, "low": self.low, "high": self.high, "level": self.level}


def mean_ci(x: np.ndarray, level: float = LEVEL) -> Interval:
    """Mean of samples x (n,) with its BCa bootstrap interval; a constant or single sample
    has the degenerate interval [mean, mean]."""
    x = np.asarray(x, dtype=float).ravel()
    if x.size == 0:
        raise ValueError("mean_ci: no samples")
    m = float(x.mean())
    if x.size < 2 or np.all(x == x[0]):
        return Interval(m, m, m, level)
    with warnings.catch_warnings():                    # BCa degenerates on a few tiny samples
        warnings.simplefilter("ignore")
        res = stats.bootstrap((x,), np.mean, confidence_level=level, n_resamples=RESAMPLES,
                              method="BCa", random_state=RANDOM_STATE)
    low, high = res.confidence_interval
    if not (np.isfinite(low) and np.isfinite(high)):   # then the percentile interval
        res = stats.bootstrap((x,), np.mean, confidence_level=level, n_resamples=RESAMPLES,
                              method="percentile", random_state=RANDOM_STATE)
        low, high = res.confidence_interval
    return Interval(m, float(low), float(high), level)


def rate_ci(k: int, n: int, level: float = LEVEL) -> Interval:
    """Rate k/n of an event in n independent runs with its exact Clopper–Pearson interval."""
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"rate_ci: need 0 <= k <= n and n >= 1, got k={k}, n={n}")
    ci = stats.binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="exact")
    return Interval(k / n, float(ci.low), float(ci.high), level)


def rate_upper(k: int, n: int, level: float = LEVEL) -> float:
    """One-sided exact (Clopper–Pearson) upper confidence bound at ``level`` on the rate of an
    event seen k times in n runs: the upper end of the two-sided interval at 2·level − 1."""
    return rate_ci(k, n, 2.0 * level - 1.0).high


@dataclass(frozen=True)
class Paired:
    """Paired comparison of a − b on the same seeds: mean difference with its interval,
    and the two-sided Wilcoxon signed-rank p-value (1.0 when every difference is zero)."""

    difference: Interval
    p_value: float
    n: int

    def to_dict(self) -> dict[str, float]:
        return {**{f"difference_{k}": v for k, v in self.difference.to_dict().items()},
                "p_value": self.p_value, "n": self.n}


def paired(a: np.ndarray, b: np.ndarray, level: float = LEVEL) -> Paired:
    """Compare samples a (n,) and b (n,) taken on the same seeds."""
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired: samples differ in length ({a.size} and {b.size})")
    d = a - b
    p = 1.0 if np.all(d == 0) else float(stats.wilcoxon(d).pvalue)
    return Paired(mean_ci(d, level), p, int(d.size))
