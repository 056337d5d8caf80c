"""The paper's explorable sets and decision rule (eqs. 8–21) on hand-built graphs of 3–5 nodes.

Every expected value below is worked out by hand (or, for eq. 19, by numerical integration with
scipy, independently of the closed form the policy uses); the energy matrices are asymmetric
where the direction matters, so a row used in place of a column is caught.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, stats

from etsearch.choices import ReturnReserve
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.search.policy import PaperPolicy, expected_capped, idw_estimate

#: Four nodes on a line, 1 m apart, in [m].
LINE = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0]])


def rows_of(matrix: list[list[float]]) -> EnergyRows:
    """Energy rows served from a hand-written matrix E[i, j] (moves i -> j), in [J]."""
    m = np.asarray(matrix, dtype=float)
    return EnergyRows(model=None, configurations=np.zeros((m.shape[0], 6)), matrix=m)  # type: ignore[arg-type]


#: E[i, j] = 10 |i - j| J: a symmetric line.
SYMMETRIC = [[10.0 * abs(i - j) for j in range(4)] for i in range(4)]

#: Going right costs 10 J a step, going left 1 J a step.
ASYMMETRIC = [[(10.0 if j > i else 1.0) * abs(i - j) for j in range(4)] for i in range(4)]


def policy(
    matrix: list[list[float]],
    explored: dict[int, float],
    *,
    e_threshold: float,
    k_est: float = 1.0,
    k_sd: float = 0.0,
    positions: np.ndarray = LINE,
    return_reserve: ReturnReserve = ReturnReserve.BELOW_THRESHOLD,
) -> PaperPolicy:
    """The paper's policy on a hand-built graph; the paper's rule (eqs. 10-13) by default."""
    p = PaperPolicy(
        positions=positions,
        rows=rows_of(matrix),
        e_threshold=e_threshold,
        return_reserve=return_reserve,
        k_est=k_est,
        k_sd=k_sd,
        rng=np.random.default_rng(0),
    )
    for node, n in explored.items():
        p.observe(node, n)
    return p


# --- eqs. (8)-(13): the feasible and explorable sets ------------------------------------------


def test_the_feasible_set_is_what_the_energy_left_affords() -> None:
    p = policy(SYMMETRIC, {0: 5.0}, e_threshold=0.0)
    mask, exp_min, low = p.explorable(0, 15.0)  # eq. (8): E(P_0, P_j) <= 15 J
    assert mask.tolist() == [True, True, False, False]
    assert exp_min == 0 and not low
    mask, _, _ = p.explorable(0, 20.0)  # equality is feasible
    assert mask.tolist() == [True, True, True, False]


def test_above_e_threshold_the_explorable_set_is_the_feasible_set() -> None:
    p = policy(SYMMETRIC, {0: 6.0, 1: 4.0}, e_threshold=10.0)
    mask, exp_min, low = p.explorable(1, 12.0)  # eq. (9): E = 12 J > E_T = 10 J
    assert not low and exp_min == 1
    assert mask.tolist() == [True, True, True, False]


def test_the_default_rule_keeps_the_way_back_above_e_threshold_too() -> None:
    # return_reserve = always (the default): with 30 J > E_T = 10 J the paper's
    # rule allows node 3 (20 J away), the default does not (20 J there + 20 J back to node 1)
    paper = policy(SYMMETRIC, {0: 6.0, 1: 4.0}, e_threshold=10.0)
    assert paper.explorable(1, 30.0)[0].tolist() == [True, True, True, True]
    always = policy(
        SYMMETRIC, {0: 6.0, 1: 4.0}, e_threshold=10.0, return_reserve=ReturnReserve.ALWAYS
    )
    assert always.explorable(1, 30.0)[0].tolist() == [True, True, True, False]


def test_below_e_threshold_every_explorable_node_keeps_the_way_back() -> None:
    # eqs. (10)-(13): from node 1 with E = 25 J <= E_T, best explored feasible node is 1 (N = 4);
    # j is explorable when E(1, j) + E(j, 1) <= 25: 10 + 10 for j = 0 and 2, 20 + 20 for j = 3.
    p = policy(SYMMETRIC, {0: 6.0, 1: 4.0}, e_threshold=30.0)
    mask, exp_min, low = p.explorable(1, 25.0)
    assert low and exp_min == 1
    assert mask.tolist() == [True, True, True, False]
    mask, _, _ = p.explorable(1, 19.0)  # 20 J round trips no longer fit
    assert mask.tolist() == [False, True, False, False]


def test_the_way_back_is_priced_in_the_return_direction() -> None:
    # From node 0 (explored N = 2, the best) with E = 20 J <= E_T: going right costs 10 J a step,
    # coming back 1 J a step. j = 1: 10 + 1 = 11 <= 20; j = 2: 20 + 2 = 22 > 20. Pricing the way
    # back with the row (10 J a step) would drop j = 1 as well: 10 + 10 = 20 is still in, so use
    # E = 19 J to tell them apart: 11 <= 19 (column) but 20 > 19 (row).
    p = policy(ASYMMETRIC, {0: 2.0}, e_threshold=100.0)
    mask, exp_min, low = p.explorable(0, 19.0)
    assert low and exp_min == 0
    assert mask.tolist() == [True, True, False, False]


def test_exp_min_is_the_best_explored_node_that_is_still_feasible() -> None:
    # eq. (11): node 3 has the smallest N but costs 20 J from node 1; with 15 J it is out.
    p = policy(SYMMETRIC, {0: 6.0, 1: 5.0, 3: 1.0}, e_threshold=100.0)
    _, exp_min, _ = p.explorable(1, 15.0)
    assert exp_min == 1
    _, exp_min, _ = p.explorable(1, 20.0)
    assert exp_min == 3
    tie = policy(SYMMETRIC, {2: 3.0, 0: 3.0}, e_threshold=0.0)  # ties go to the lower index
    assert tie.explorable(1, 100.0)[1] == 0


# --- eqs. (4), (15)-(21): estimates and the decision ------------------------------------------


def test_idw_estimate_by_hand() -> None:
    # explored 0 (N = 4) and 3 (N = 8), K_est = 1: node 1 is 1 m and 2 m away -> weights 1, 1/2
    est, nearest = idw_estimate(LINE, [0, 3], [4.0, 8.0], 1.0)
    np.testing.assert_allclose(est, [4.0, (4 + 8 / 2) / 1.5, (4 / 2 + 8) / 1.5, 8.0])
    np.testing.assert_allclose(nearest, [0.0, 1.0, 1.0, 0.0])
    est, _ = idw_estimate(LINE, [0, 3], [4.0, 8.0], 2.0)  # weights 1, 1/4
    np.testing.assert_allclose(est[1], (4 + 8 / 4) / 1.25)


def _capped_by_quadrature(mu: float, sigma: float, cap: float) -> float:
    """E[min(Z, cap)], Z ~ N(mu, sigma²), by numerical integration (independent of eq. 19)."""
    below, _ = integrate.quad(lambda z: z * stats.norm.pdf(z, mu, sigma), -np.inf, cap)
    return below + cap * stats.norm.sf(cap, mu, sigma)


@pytest.mark.parametrize(
    ("mu", "sigma", "cap"), [(5.3, 10.0, 4.0), (2.0, 0.5, 4.0), (4.0, 1.0, 4.0), (9.0, 0.1, 4.0)]
)
def test_eq19_closed_form_against_quadrature(mu: float, sigma: float, cap: float) -> None:
    got = expected_capped(np.array([mu]), np.array([sigma]), cap)[0]
    assert got == pytest.approx(_capped_by_quadrature(mu, sigma, cap), rel=1e-7, abs=1e-9)
    assert expected_capped(np.array([mu]), np.array([0.0]), cap)[0] == min(mu, cap)


def test_the_decision_takes_the_smallest_modified_estimate() -> None:
    # explored 0 (N = 4) and 3 (N = 8), current 3, plenty of energy, K_est = 1, K_sd = 10 /m.
    # eq. (15)-(17): mu = IDW estimate, sigma = K_sd x distance to the nearest explored node,
    # cap = N of exp_min = 4. Explored nodes are worth min(N, cap) = 4, node 1 less than 4.
    k_sd = 10.0
    p = policy(SYMMETRIC, {0: 4.0, 3: 8.0}, e_threshold=0.0, k_sd=k_sd)
    mu1, mu2 = (4 + 8 / 2) / 1.5, (4 / 2 + 8) / 1.5
    v1 = _capped_by_quadrature(mu1, k_sd * 1.0, 4.0)
    v2 = _capped_by_quadrature(mu2, k_sd * 1.0, 4.0)
    assert v1 < v2 < 4.0
    decision = p.decide(3, 1000.0)
    assert decision.next_node == 1
    assert decision.value == pytest.approx(v1, rel=1e-7)
    assert decision.n_explorable == 4 and decision.exp_min == 0 and not decision.low_energy


def test_ties_at_the_cap_bring_the_search_back_to_its_best_node() -> None:
    # K_sd = 0 (greedy): every candidate is worth min(mu, 4) = 4; the smaller mu wins the tie,
    # which is the measured N = 4 at node 0: a finishing search returns to its best node.
    p = policy(SYMMETRIC, {0: 4.0, 3: 8.0}, e_threshold=0.0, k_sd=0.0)
    decision = p.decide(3, 1000.0)
    assert decision.next_node == 0 and decision.value == 4.0
    assert p.decide(0, 1000.0).next_node == 0  # there already: stay, i.e. stop (section 3)


def test_below_e_threshold_the_decision_only_picks_nodes_with_a_way_back() -> None:
    # Same map, but from node 0 with 15 J <= E_T: only node 0 keeps a way back
    # (E(0, 1) + E(1, 0) = 20 J > 15 J), so the policy stays although node 1 looks better.
    p = policy(SYMMETRIC, {0: 4.0, 3: 8.0}, e_threshold=100.0, k_sd=10.0)
    decision = p.decide(0, 15.0)
    assert decision.low_energy and decision.n_explorable == 1
    assert decision.next_node == 0
    assert p.decide(0, 25.0).next_node == 1  # 20 J round trip fits: explore


def test_the_sampled_evaluation_draws_once_per_candidate() -> None:
    k_sd = 10.0
    p = policy(SYMMETRIC, {0: 4.0, 3: 8.0}, e_threshold=0.0, k_sd=k_sd)
    p.evaluation = "sampled"  # type: ignore[assignment]
    p.rng = np.random.default_rng(7)
    z = np.random.default_rng(7).standard_normal(4)
    mu = np.array([4.0, (4 + 8 / 2) / 1.5, (4 / 2 + 8) / 1.5, 8.0])
    sigma = k_sd * np.array([0.0, 1.0, 1.0, 0.0])
    values = np.minimum(mu + sigma * z, 4.0)
    order = np.lexsort((np.arange(4), np.asarray(SYMMETRIC)[3], mu, values))
    decision = p.decide(3, 1000.0)
    assert decision.next_node == int(order[0])
    assert decision.value == pytest.approx(values[order[0]])


def test_three_nodes_a_triangle_with_an_unaffordable_corner() -> None:
    # A triangle: 0 -> 1 costs 5 J, 0 -> 2 costs 50 J, 1 -> 2 costs 5 J (and back the same).
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    matrix = [[0.0, 5.0, 50.0], [5.0, 0.0, 5.0], [50.0, 5.0, 0.0]]
    p = policy(matrix, {0: 9.0}, e_threshold=0.0, k_sd=5.0, positions=tri)
    mask, _, _ = p.explorable(0, 10.0)
    assert mask.tolist() == [True, True, False]  # node 2 directly is too dear
    decision = p.decide(0, 10.0)
    assert decision.next_node == 1 and decision.n_feasible == 2
