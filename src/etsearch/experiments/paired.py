"""Paired comparison of two policies over the same (scenario, seed) runs.

Two policies of a benchmark run from the same starts on the same fields, so their final regrets
pair up run by run; the paired difference removes what a cell's start and field add to both
(a far start, a hard field), which the per-policy intervals of the table keep. The mean of the
differences gets a Student t interval; the Wilcoxon signed-rank test (``scipy.stats.wilcoxon``,
zero differences dropped, Wilcoxon's rule) says how likely such a one-sided shift of the signs
and ranks is under no difference, without assuming the differences are normal.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from etsearch.errors import ArgumentError
from etsearch.experiments.intervals import mean_interval

__all__ = ["PairedDifference", "paired_difference"]


@dataclass(frozen=True)
class PairedDifference:
    """The paired difference of a metric, policy minus baseline, over matched runs.

    Attributes:
        mean_difference: Mean of policy − baseline (negative: the policy is lower).
        ci95: Its 95 % Student t interval, [low, high] (the mean twice for one pair).
        wilcoxon_p: Two-sided p of the Wilcoxon signed-rank test; 1.0 where every difference
            is zero (nothing to test).
        pairs: Number of matched runs.
        nonzero: Of those, the pairs that differ (what the test ranks).
    """

    mean_difference: float
    ci95: tuple[float, float]
    wilcoxon_p: float
    pairs: int
    nonzero: int

    def to_dict(self) -> dict[str, Any]:
        """``mean_difference``, ``ci95`` as [low, high], ``wilcoxon_p``, ``pairs``, ``nonzero``."""
        return {
            "mean_difference": self.mean_difference,
            "ci95": [self.ci95[0], self.ci95[1]],
            "wilcoxon_p": self.wilcoxon_p,
            "pairs": self.pairs,
            "nonzero": self.nonzero,
        }


def paired_difference(policy: Sequence[float], baseline: Sequence[float]) -> PairedDifference:
    """Policy minus baseline, run by run (the i-th values are the same scenario and seed).

    Args:
        policy: The policy's metric per run, shape (n,).
        baseline: The baseline's, same runs in the same order, shape (n,).

    Raises:
        ArgumentError: The two differ in length, are empty, or hold a value that is not finite.
    """
    from scipy.stats import wilcoxon

    a = np.asarray(policy, dtype=float)
    b = np.asarray(baseline, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0:
        raise ArgumentError(
            f"paired_difference needs two equal, non-empty lists of runs; got {a.shape} "
            f"and {b.shape}"
        )
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ArgumentError("paired_difference: every value must be finite")
    d = a - b
    nonzero = int(np.count_nonzero(d))
    iv = mean_interval(d.tolist())
    low, high = (iv.low, iv.high) if d.size > 1 else (iv.value, iv.value)
    p = 1.0
    if nonzero:
        p = float(wilcoxon(d, zero_method="wilcox").pvalue)
        if not math.isfinite(p):
            p = 1.0
    return PairedDifference(float(iv.value), (float(low), float(high)), p, int(d.size), nonzero)
