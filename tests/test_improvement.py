"""The expected improvement below the cap in log space (eq. 19 where double precision fails)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from etsearch.choices import Evaluation
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.search.improvement import expected_capped, log_improvement
from etsearch.search.policy import PaperPolicy

# log EI at μ = 10, σ = 0.5, cap = μ − z σ (z = (μ − cap)/σ), from mpmath at 60 digits:
# log(σ (α Φ(α) + φ(α))) with α = −z
REFERENCE = {
    -5.0: 0.916290742566486,
    0.0: -1.612085713764618,
    1.0: -3.1782682062725867,
    2.0: -5.4619307044770595,
    5.0: -17.437448343220936,
    10.0: -56.2462692166823,
    40.0: -808.9917155371799,
    1000.0: -500015.4275992717,
    1e5: -5000000024.637937,
    1e8: -5000000000000038.0,
}


@pytest.mark.parametrize("z", sorted(REFERENCE))
def test_log_improvement_matches_the_exact_value(z) -> None:
    mu, sigma = 10.0, 0.5
    got = log_improvement(np.array([mu]), np.array([sigma]), mu - z * sigma)[0]
    assert math.isfinite(got)
    assert got == pytest.approx(REFERENCE[z], rel=2e-15, abs=2e-15)


@pytest.mark.parametrize("z", [5.0, 10.0, 40.0])
def test_an_unexplored_node_far_above_the_cap_still_ranks_below_it(z) -> None:
    """At (μ − c)/σ = 5, 10, 40 the direct N̂ is the cap (10 and 40) or within 1e-6 of it, but
    the log improvement is finite, so the node ranks before every explored node (−inf)."""
    mu, sigma = 10.0, 0.5
    cap = mu - z * sigma
    direct = expected_capped(np.array([mu, cap]), np.array([sigma, 0.0]), cap)
    log_ei = log_improvement(np.array([mu, cap]), np.array([sigma, 0.0]), cap)
    assert direct[1] == cap and log_ei[1] == -np.inf  # the explored node at the cap
    assert math.isfinite(log_ei[0]) and log_ei[0] > log_ei[1]
    if z >= 10.0:  # the check can fail: the direct form ties the node with the cap
        assert direct[0] == cap
    else:
        assert 0.0 < cap - direct[0] < 1e-5
        assert math.log(cap - direct[0]) == pytest.approx(log_ei[0], rel=1e-6)


def test_log_improvement_agrees_with_the_direct_form_where_that_is_exact() -> None:
    rng = np.random.default_rng(3)
    mu = rng.uniform(2.0, 20.0, 500)
    sigma = rng.uniform(0.1, 5.0, 500)
    cap = 8.0
    direct = cap - expected_capped(mu, sigma, cap)
    ok = direct > 1e-6
    assert ok.sum() > 100
    np.testing.assert_allclose(np.exp(log_improvement(mu, sigma, cap))[ok], direct[ok], rtol=1e-9)


def test_zero_sigma_is_the_plain_gap() -> None:
    got = log_improvement(np.array([3.0, 5.0, 7.0]), np.zeros(3), 5.0)
    assert got[0] == pytest.approx(math.log(2.0)) and got[1] == -np.inf and got[2] == -np.inf


def _line_policy(evaluation: Evaluation) -> PaperPolicy:
    """Ten nodes on a line, 1 m apart, every move 1 J; nodes 0 and 1 measured, node 1 best."""
    positions = np.column_stack([np.arange(10.0), np.zeros(10), np.zeros(10)])
    matrix = np.ones((10, 10)) - np.eye(10)
    policy = PaperPolicy(
        positions=positions,
        rows=EnergyRows(model=None, configurations=np.zeros((10, 6)), matrix=matrix),  # type: ignore[arg-type]
        e_threshold=0.0,
        k_est=1.0,  # Ñ = 16.7 (node 2) to 19.4 (node 9)
        k_sd=0.1,  # σ = 0.1 per metre from node 1: (μ − c)/σ = 12 (node 9) to 67 (node 2)
        evaluation=evaluation,
    )
    policy.observe(0, 30.0)
    policy.observe(1, 10.0)
    return policy


def test_the_paper_policy_goes_on_where_the_direct_form_stops() -> None:
    """Far above the cap, the direct N̂ ties every unexplored node with the best explored one and
    the search stops there; ranked by log EI it goes on, to the node of the largest EI (9: the
    widest σ)."""
    exact = _line_policy(Evaluation.EXPECTED).decide(1, 100.0)
    direct = _line_policy(Evaluation.EXPECTED_DIRECT).decide(1, 100.0)
    assert direct.next_node == 1 and direct.value == 10.0  # the current node: stop
    assert exact.next_node == 9 and exact.value == 10.0  # N̂ rounds to the cap, its rank does not
