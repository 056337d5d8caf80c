"""``safe_bo``: its expected improvement, its surrogate, its returnable choices and its stop."""

from __future__ import annotations

import numpy as np
import pytest

from etsearch.search.baselines import make_policy
from etsearch.search.safe_bo import SafeBoPolicy, lognormal_ei
from test_returnability import MatrixRows


def test_lognormal_ei_matches_monte_carlo() -> None:
    rng = np.random.default_rng(7)
    mu = np.array([np.log(30.0), np.log(50.0), np.log(80.0)])
    var = np.array([0.04, 0.25, 1.0])
    best = 45.0
    z = rng.standard_normal((400_000, 1))
    mc = np.maximum(best - np.exp(mu + np.sqrt(var) * z), 0.0).mean(axis=0)
    np.testing.assert_allclose(lognormal_ei(mu, var, best), mc, rtol=1e-2)


def test_lognormal_ei_without_uncertainty_is_the_plain_gap() -> None:
    out = lognormal_ei(np.log([10.0, 60.0]), np.zeros(2), 40.0)
    np.testing.assert_allclose(out, [30.0, 0.0])


def _grid(step: float = 0.02, n: int = 9) -> np.ndarray:
    ax = np.arange(n) * step
    return np.array([[x, y, 0.0] for x in ax for y in ax])


def _policy(positions: np.ndarray, matrix: np.ndarray | None = None, noise: float = 0.0):
    if matrix is None:
        d = np.linalg.norm(positions[:, None] - positions[None], axis=2)
        matrix = 100.0 * d + 10.0 * (d > 0)  # 10 J a move plus 100 J/m
    return SafeBoPolicy(
        positions=positions,
        rows=MatrixRows(matrix),  # type: ignore[arg-type]
        e_threshold=0.0,
        estimator_noise=noise,
    )


def test_the_posterior_interpolates_and_forgets_far_away() -> None:
    p = np.vstack([_grid(), [[2.0, 2.0, 0.0]]])  # and one node 2 m away
    far = len(p) - 1
    policy = _policy(p)
    rng = np.random.default_rng(0)
    for node in rng.choice(far, 12, replace=False):
        policy.observe(int(node), float(np.exp(3.0 + 5.0 * p[node, 0])))
    mean, var = policy.posterior(refit=True)
    for node, n_measured in policy.explored.items():
        assert mean[node] == pytest.approx(np.log(n_measured), abs=0.02)
        assert var[node] <= 1e-3  # at most the noise floor (no estimator noise here)
    s2, share = policy._hyper  # chosen by marginal likelihood
    prior = max(share * s2, policy.well_sd**2) + (1.0 - share) * s2
    assert var[far] == pytest.approx(prior, rel=1e-6)
    y = np.log(list(policy.explored.values()))
    assert mean[far] == pytest.approx(y.mean(), rel=1e-6)
    s = policy.surrogate()
    assert s is not None and s.shape == (len(p),)


def test_a_three_centimetre_well_is_not_smoothed_away() -> None:
    # A flat field (N = 64) measured on a 2 cm grid with one node at N = 4: the posterior at
    # that node stays near 4, not near the plateau.
    p = _grid()
    policy = _policy(p)
    well = 41  # an odd index: not among the plateau measurements
    for node in range(0, len(p), 2):
        policy.observe(node, 64.0)
    policy.observe(well, 4.0)
    mean, _ = policy.posterior(refit=True)
    assert np.exp(mean[well]) < 8.0
    assert np.exp(np.median(mean)) == pytest.approx(64.0, rel=0.1)


def test_decisions_stay_in_the_returnable_set_and_move_home_at_the_end() -> None:
    p = _grid(n=5)
    policy = _policy(p)
    policy.observe(12, 30.0)
    energy = 60.0
    current = 12
    for _ in range(50):
        mask, _, _ = policy.explorable(current, energy)
        decision = policy.decide(current, energy)
        if decision.next_node == current:
            break
        assert mask[decision.next_node]
        energy -= policy.rows.row(current)[decision.next_node]
        current = decision.next_node
        if current not in policy.explored:
            policy.observe(current, float(20.0 + 10.0 * np.sin(7.0 * p[current, 0])))
        assert energy >= policy.rows.row(current)[policy.home()] - 1e-9
    assert current == policy.finish(current, energy).next_node


def test_it_stops_when_nothing_is_expected_to_beat_the_incumbent() -> None:
    # A plateau at N = 64 measured everywhere but at two corners, and one node at N = 8: neither
    # corner, surrounded by the plateau, is expected to save 0.05 frames below 8, so at the good
    # node it stops with 1 MJ left.
    p = _grid(n=7)
    policy = _policy(p)
    policy.observe(25, 8.0)
    for node in range(1, len(p) - 1):
        policy.observe(node, 64.0)
    assert policy.decide(25, 1e6).next_node == 25
    # Elsewhere its stop is the move to the incumbent (the lowest posterior mean).
    assert policy.decide(3, 1e6).next_node == 25


def test_it_explores_while_a_node_may_still_beat_the_incumbent() -> None:
    # The same plateau without the good node: every unmeasured node may hide a well (the well
    # term's prior variance), so it keeps measuring.
    p = _grid(n=7)
    policy = _policy(p)
    for node in range(0, len(p), 3):
        policy.observe(node, 64.0)
    decision = policy.decide(0, 1e6)
    assert decision.next_node not in policy.explored


def test_it_prefers_the_informative_move_to_the_cheap_one() -> None:
    # Node 0 measured; node 1 sits 1 mm away (tiny move, almost no information), node 2 is
    # 10 cm away (independent under the well term). EI / (E + 1 J) would take node 1.
    p = np.array([[0.0, 0, 0], [0.001, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.3, 0, 0]])
    m = np.full((5, 5), 50.0)
    np.fill_diagonal(m, 0.0)
    m[0, 1] = m[1, 0] = 0.5
    policy = _policy(p, m)
    policy.observe(0, 40.0)
    assert policy.decide(0, 1e4).next_node != 1


def test_the_registry_builds_it_and_is_deterministic() -> None:
    p = _grid(n=5)
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    rows = MatrixRows(100.0 * d + 10.0 * (d > 0))

    def run() -> list[int]:
        policy = make_policy(
            "safe_bo",
            positions=p,
            rows=rows,
            e_threshold=0.0,
            rng=np.random.default_rng(0),
            estimator_noise=0.1,
        )
        assert isinstance(policy, SafeBoPolicy) and policy.estimator_noise == 0.1
        policy.observe(3, 40.0)
        current, energy, visited = 3, 200.0, [3]
        for _ in range(10):
            nxt = policy.decide(current, energy).next_node
            if nxt == current:
                break
            energy -= rows.row(current)[nxt]
            current = nxt
            policy.observe(current, float(30.0 + current))
            visited.append(current)
        return visited

    assert run() == run()
