"""Confidence intervals over seeds: Wilson for fractions, Student t for means, against scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from etsearch import ArgumentError
from etsearch.experiments.intervals import mean_interval, wilson_interval


def test_wilson_by_hand_for_3_of_20() -> None:
    # p = 0.15, z = 1.959964: centre (0.15 + z²/40) / (1 + z²/20), half-width as in Wilson (1927).
    z = 1.959963984540054
    centre = (0.15 + z * z / 40) / (1 + z * z / 20)
    half = z * math.sqrt(0.15 * 0.85 / 20 + z * z / 1600) / (1 + z * z / 20)
    got = wilson_interval(3, 20)
    assert got.value == pytest.approx(0.15)
    assert (got.low, got.high) == pytest.approx((centre - half, centre + half), rel=1e-12)
    assert (got.low, got.high) == pytest.approx((0.05236, 0.36041), abs=5e-5)


@pytest.mark.parametrize(("k", "n"), [(0, 20), (1, 20), (10, 20), (19, 20), (20, 20), (7, 9)])
def test_wilson_matches_scipy(k: int, n: int) -> None:
    ref = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    got = wilson_interval(k, n)
    assert (got.low, got.high) == pytest.approx((ref.low, ref.high), rel=1e-9, abs=1e-12)
    assert 0.0 <= got.low <= got.value <= got.high <= 1.0
    assert got.high - got.low > 0  # not empty at 0 or n successes


def test_mean_interval_matches_scipy() -> None:
    values = np.random.default_rng(7).normal(1.0e4, 40.0, size=20)
    ref = stats.t.interval(0.95, 19, loc=values.mean(), scale=stats.sem(values))
    got = mean_interval(list(values))
    assert got.value == pytest.approx(values.mean())
    assert (got.low, got.high) == pytest.approx(ref, rel=1e-12)
    assert mean_interval([5.0]) == mean_interval([5.0, 5.0]).__class__(5.0, 5.0, 5.0, 1)


@pytest.mark.parametrize(
    ("call", "pattern"),
    [
        (lambda: wilson_interval(3, 0), "n >= 1"),
        (lambda: wilson_interval(21, 20), "0 <= successes <= n"),
        (lambda: wilson_interval(1, 2, confidence=1.0), "confidence"),
        (lambda: mean_interval([]), "at least one value"),
    ],
)
def test_bad_inputs_are_refused(call, pattern: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ArgumentError, match=pattern):
        call()
