"""Confidence intervals and paired tests (scipy.stats): Wilson 95 % for rates, Student-t 95 % for
means, signed-rank and exact McNemar tests for paired episodes."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

LEVEL = 0.95


def wilson_interval(successes: int, n: int) -> tuple[float, float]:
    """Wilson score 95 % interval of a binomial rate successes/n (0, 1 when n = 0)."""
    if n == 0:
        return 0.0, 1.0
    ci = stats.binomtest(int(successes), int(n)).proportion_ci(LEVEL, method="wilson")
    p = successes / n
    # Clamp: rounding must never put the observed rate outside its own interval.
    return max(0.0, min(ci.low, p)), min(1.0, max(ci.high, p))


def mean_interval(values) -> tuple[float, float, float]:
    """(mean, low, high) with a Student-t 95 % interval; low = high = mean for one value or no
    spread."""
    x = np.asarray(list(values), dtype=float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    sd = float(x.std(ddof=1)) if x.size > 1 else 0.0
    if sd == 0.0:
        return mean, mean, mean
    half = float(stats.t.ppf(0.5 + LEVEL / 2, x.size - 1)) * sd / math.sqrt(x.size)
    return mean, mean - half, mean + half


def signed_rank_p(differences) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired differences (1 when all are zero)."""
    d = np.asarray(list(differences), dtype=float)
    if d.size == 0 or not np.any(d != 0):
        return 1.0
    return float(stats.wilcoxon(d, zero_method="wilcox").pvalue)


def mcnemar_exact_p(only_first: int, only_second: int) -> float:
    """Exact (binomial) two-sided McNemar p-value from the discordant pairs: episodes where only
    the first driver had the event, and only the second (1 when there are none)."""
    n = only_first + only_second
    if n == 0:
        return 1.0
    return float(stats.binomtest(only_first, n, 0.5).pvalue)
