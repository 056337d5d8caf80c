"""The paired comparison of two policies (experiments.paired)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import ttest_rel, wilcoxon

from etsearch.errors import ArgumentError
from etsearch.experiments.paired import paired_difference


def test_a_shift_is_found_and_matches_scipy() -> None:
    rng = np.random.default_rng(0)
    base = rng.exponential(2.0, 40)  # each run's difficulty, shared by both policies
    better = base - 0.5 + rng.normal(0.0, 0.2, 40)
    got = paired_difference(better, base)
    d = better - base
    assert got.mean_difference == pytest.approx(d.mean())
    assert got.ci95[0] < got.mean_difference < got.ci95[1] < 0.0
    assert got.wilcoxon_p == pytest.approx(wilcoxon(d).pvalue) and got.wilcoxon_p < 1e-6
    # the interval is the paired t interval: its p is below 5 % exactly when it excludes 0
    assert ttest_rel(better, base).pvalue < 0.05
    assert (got.pairs, got.nonzero) == (40, 40)


def test_pairing_removes_the_shared_difficulty() -> None:
    """Unpaired, the runs' spread hides a small shift; paired, it does not (the check can fail:
    the same values shuffled lose the pairing and the interval straddles zero)."""
    rng = np.random.default_rng(1)
    base = rng.exponential(5.0, 30)
    policy = base - 0.3 + rng.normal(0.0, 0.1, 30)
    assert paired_difference(policy, base).ci95[1] < 0.0
    shuffled = paired_difference(rng.permutation(policy), base)
    assert shuffled.ci95[0] < 0.0 < shuffled.ci95[1]


def test_no_difference_is_p_one() -> None:
    got = paired_difference([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert (got.mean_difference, got.ci95, got.wilcoxon_p, got.nonzero) == (0.0, (0.0, 0.0), 1.0, 0)
    assert got.to_dict()["ci95"] == [0.0, 0.0]


@pytest.mark.parametrize(
    ("a", "b", "match"),
    [([1.0], [1.0, 2.0], "equal"), ([], [], "non-empty"), ([np.nan], [1.0], "finite")],
)
def test_bad_inputs_are_refused(a, b, match) -> None:
    with pytest.raises(ArgumentError, match=match):
        paired_difference(a, b)
