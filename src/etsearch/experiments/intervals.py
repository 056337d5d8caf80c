"""95 % confidence intervals of the figures a sweep or a benchmark reports over seeds.

A fraction of seeds (reached the global minimum) gets the Wilson score interval, which stays
inside [0, 1] and is not empty at 0 or n successes; a mean over seeds gets the Student-t
interval. Both are what ``etsearch bench policies`` reports (docs/policies.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from scipy import stats

from etsearch.errors import ArgumentError

__all__ = ["Interval", "mean_interval", "wilson_interval"]


@dataclass(frozen=True)
class Interval:
    """An estimate and its confidence interval.

    Attributes:
        value: The estimate (the fraction or the mean), in the unit of the data.
        low: Lower end, same unit.
        high: Upper end, same unit.
        n: Number of observations (seeds).
    """

    value: float
    low: float
    high: float
    n: int


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> Interval:
    """Wilson score interval of a binomial fraction ``successes / n``.

    Args:
        successes: Number of successes, 0 to ``n``.
        n: Number of trials, at least 1.
        confidence: Two-sided confidence level, in (0, 1).

    Returns:
        The fraction and its interval, inside [0, 1].

    Raises:
        ArgumentError: ``n`` < 1, ``successes`` outside [0, n] or ``confidence`` outside (0, 1).
    """
    if n < 1 or not 0 <= successes <= n:
        raise ArgumentError(f"need 0 <= successes <= n and n >= 1, got {successes} of {n}")
    if not 0.0 < confidence < 1.0:
        raise ArgumentError(f"confidence must be in (0, 1), got {confidence}")
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return Interval(p, max(0.0, centre - half), min(1.0, centre + half), n)


def mean_interval(values: Sequence[float], confidence: float = 0.95) -> Interval:
    """Student-t interval of the mean of ``values``; a single value has a zero-width interval.

    Args:
        values: The observations, at least one, in any unit.
        confidence: Two-sided confidence level, in (0, 1).

    Returns:
        The mean and its interval, in the unit of ``values``.

    Raises:
        ArgumentError: No values, or ``confidence`` outside (0, 1).
    """
    n = len(values)
    if n == 0:
        raise ArgumentError("need at least one value for a mean")
    if not 0.0 < confidence < 1.0:
        raise ArgumentError(f"confidence must be in (0, 1), got {confidence}")
    mean = math.fsum(values) / n
    if n == 1:
        return Interval(mean, mean, mean, 1)
    sd = math.sqrt(math.fsum((v - mean) ** 2 for v in values) / (n - 1))
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) * sd / math.sqrt(n)
    return Interval(mean, mean - half, mean + half, n)
