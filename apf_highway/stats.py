"""Confidence intervals: Wilson 95 % for rates, Student-t 95 % for means."""

from __future__ import annotations

import math

import numpy as np

Z95 = 1.959963984540054
# Two-sided 97.5 % quantiles of Student's t for small samples; the normal value beyond.
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
         9: 2.262, 10: 2.228, 12: 2.179, 15: 2.131, 20: 2.086, 25: 2.060, 30: 2.042, 40: 2.021,
         60: 2.000, 120: 1.980}


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial rate successes/n (0, 1 when n = 0)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / denom
    # Clamp: rounding must never put the observed rate outside its own interval.
    return max(0.0, min(centre - half, p)), min(1.0, max(centre + half, p))


def t_quantile(dof: int) -> float:
    """97.5 % quantile of Student's t with `dof` degrees of freedom (table, conservative)."""
    if dof <= 0:
        return float("inf")
    for k in sorted(_T975):
        if dof <= k:
            return _T975[k]
    return Z95


def mean_interval(values) -> tuple[float, float, float]:
    """(mean, low, high) with a Student-t 95 % interval; low = high = mean for one value."""
    x = np.asarray(list(values), dtype=float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if x.size == 1:
        return mean, mean, mean
    half = t_quantile(x.size - 1) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return mean, mean - half, mean + half
