"""``safe_bo``: its expected improvement, its surrogate, its returnable choices and its stop."""

from __future__ import annotations

import numpy as np
import pytest

from etsearch.search.baselines import make_policy
from etsearch.search.safe_bo import SafeBoPolicy, budget_gain, lognormal_ei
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


# --- the growing factorisation and the decisions it keeps -----------------------------------


def test_the_growing_posterior_matches_a_direct_solve() -> None:
    from etsearch.search.gp_factor import GrowingPosterior

    rng = np.random.default_rng(3)
    p = rng.uniform(0.0, 0.5, size=(60, 3))
    r = np.linalg.norm(p[:, None] - p[None], axis=2)
    kern = 0.7 * (1.0 + np.sqrt(3.0) * r / 0.1) * np.exp(-np.sqrt(3.0) * r / 0.1)
    nodes = [int(i) for i in rng.choice(60, 25, replace=False)]
    y = rng.normal(size=25)
    grown = GrowingPosterior(60, 0.7, 0.01)
    for i, node in enumerate(nodes):
        grown.append(node, float(y[i]), kern[node])
    fresh = GrowingPosterior(60, 0.7, 0.01)
    fresh.rebuild(nodes, y, kern[np.ix_(nodes, nodes)], kern[nodes])
    a = kern[np.ix_(nodes, nodes)] + 0.01 * np.eye(25)
    m0 = float(y.mean())
    mean = m0 + kern[:, nodes] @ np.linalg.solve(a, y - m0)
    var = 0.7 - np.einsum("nk,kn->n", kern[:, nodes], np.linalg.solve(a, kern[nodes]))
    for gp in (grown, fresh):
        got_mean, got_var = gp.posterior(m0)
        np.testing.assert_allclose(got_mean, mean, atol=1e-9)
        np.testing.assert_allclose(got_var, np.maximum(var, 0.0), atol=1e-9)
    # A wrong diagonal (no noise in the direct solve) is detected: the check can fail.
    wrong = m0 + kern[:, nodes] @ np.linalg.solve(a - 0.01 * np.eye(25), y - m0)
    assert not np.allclose(grown.posterior(m0)[0], wrong, atol=1e-6)


class _Fresh(SafeBoPolicy):
    """``safe_bo`` that factorises from scratch at every call (the computation before the
    rank-one updates)."""

    def posterior(self, *, refit: bool = False):  # type: ignore[no-untyped-def]
        self._gp = None
        return super().posterior(refit=refit)


def _run(policy: SafeBoPolicy, field_n: np.ndarray, energy: float, rng_seed: int = 0) -> list[int]:
    rng = np.random.default_rng(rng_seed)
    current = 0
    policy.observe(current, float(field_n[current] * (1 + 0.15 * rng.standard_normal()) ** 2))
    visited = [current]
    for _ in range(200):
        nxt = policy.decide(current, energy).next_node
        if nxt == current:
            break
        energy -= policy.rows.row(current)[nxt]
        current = nxt
        visited.append(current)
        if current not in policy.explored:
            noisy = field_n[current] * (1 + 0.15 * rng.standard_normal()) ** 2
            policy.observe(current, float(noisy))
    return visited


@pytest.mark.parametrize("lookahead", [False, True])
def test_rank_one_updates_take_the_same_decisions_as_fresh_factorisations(lookahead: bool) -> None:
    p = _grid(step=0.03, n=12)
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    rows = MatrixRows(100.0 * d + 10.0 * (d > 0))
    field_n = 40.0 - 30.0 * np.exp(-np.sum((p - [0.2, 0.25, 0.0]) ** 2, axis=1) / 0.01)
    runs = []
    for cls in (SafeBoPolicy, _Fresh):
        policy = cls(
            positions=p,
            rows=rows,  # type: ignore[arg-type]
            e_threshold=0.0,
            estimator_noise=0.15,
            budget_lookahead=lookahead,
        )
        runs.append(_run(policy, field_n, 1500.0))
    assert len(runs[0]) > 20
    assert runs[0] == runs[1]


def test_beyond_ml_max_the_hyperparameters_wait_for_the_count_to_double() -> None:
    p = _grid(step=0.02, n=12)
    policy = _policy(p)
    policy.ml_max = 20
    rng = np.random.default_rng(0)
    order = rng.permutation(len(p))
    for node in order[:30]:
        policy.observe(int(node), float(rng.uniform(10, 60)))
    policy.posterior(refit=True)
    assert policy._hyper_k == 30
    for node in order[30:59]:
        policy.observe(int(node), float(rng.uniform(10, 60)))
    policy.posterior(refit=True)
    assert policy._hyper_k == 30  # 59 < 2 · 30: the last choice is kept
    policy.observe(int(order[59]), 30.0)
    policy.posterior(refit=True)
    assert policy._hyper_k == 60


# --- the stop rule that values the energy left ----------------------------------------------


def test_budget_gain_of_one_node_is_its_expected_improvement() -> None:
    mu, var = np.log([30.0, 50.0, 80.0]), np.array([0.04, 0.25, 1.0])
    for i in range(3):
        assert budget_gain(mu[[i]], var[[i]], 45.0) == pytest.approx(
            float(lognormal_ei(mu[[i]], var[[i]], 45.0)[0]), rel=2e-3
        )


def test_budget_gain_matches_monte_carlo_for_independent_nodes() -> None:
    rng = np.random.default_rng(11)
    mu, var, best = np.log([60.0, 55.0, 70.0, 40.0]), np.array([0.3, 0.5, 1.0, 0.1]), 35.0
    y = mu + np.sqrt(var) * rng.standard_normal((400_000, 4))
    mc = np.maximum(best - np.exp(y).min(axis=1), 0.0).mean()
    gain = budget_gain(mu, var, best)
    assert gain == pytest.approx(mc, rel=1e-2)
    # Many small chances add up: the joint gain exceeds the largest single one by far.
    assert gain > 2.0 * lognormal_ei(mu, var, best).max()


def test_the_energy_left_keeps_it_searching_where_one_measurement_would_not() -> None:
    # A plateau (N = 64) measured on a 2 cm grid, the incumbent N = 20 at node 0; 80 far nodes
    # 0.5–4.5 m away, each a small chance of a deep well. No single one is expected to save 0.05 N,
    # all of them together are: with energy for many moves it goes on, with energy for one move
    # (or under the single-measurement rule) it stops.
    near = _grid(n=7)
    far = np.column_stack([np.linspace(0.5, 4.5, 80), np.full(80, 0.5), np.zeros(80)])
    p = np.vstack([near, far])
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    rows = MatrixRows(100.0 * d + 10.0 * (d > 0))

    def decide(energy: float, lookahead: bool) -> int:
        policy = SafeBoPolicy(
            positions=p,
            rows=rows,  # type: ignore[arg-type]
            e_threshold=0.0,
            budget_lookahead=lookahead,
            well_sd=0.05,
            min_prior_sd=0.2,
        )
        policy.observe(0, 20.0)
        for node in range(1, len(near)):
            policy.observe(node, 64.0)
        mean, var = policy.posterior(refit=True)
        cand = np.arange(len(near), len(p))
        single = lognormal_ei(mean[cand], var[cand], float(np.exp(mean[0])))
        assert single.max() < policy.min_gain
        assert budget_gain(mean[cand], var[cand], float(np.exp(mean[0]))) > policy.min_gain
        return policy.decide(0, energy).next_node

    assert decide(1e5, lookahead=True) >= len(near)
    assert decide(1e5, lookahead=False) == 0
    assert decide(250.0, lookahead=True) == 0  # one move and back: no budget to look ahead


def test_decision_timing_grows_the_map_and_reports_its_figures() -> None:
    from etsearch.config.scenario import parse_scenario
    from etsearch.errors import ArgumentError
    from etsearch.experiments.policy_benchmark import _interval, decision_timing

    sc = parse_scenario(
        {
            "name": "timing",
            "space": {"grid_resolution": 0.08},
            "energy": {"e_bound": 1e7, "e_threshold": 1e6, "samples": 16},
            "policy": {"name": "safe_bo"},
        }
    )
    t = decision_timing(sc, 10, decisions=3)
    assert t.measured == 10 and t.nodes > 10 and 0 < t.candidates <= t.nodes - 10
    assert t.decisions == 3 and t.first_ms > 0 and t.max_ms >= t.mean_ms > 0
    assert t.max_cpu_ms >= t.cpu_ms >= 0.0 and t.first_cpu_ms >= 0.0
    with pytest.raises(ArgumentError, match="measured = 0"):
        decision_timing(sc, 0)
    # The benchmark's intervals are those of etsearch.experiments.intervals.
    assert _interval([1.0, 0.0, 0.0, 1.0], True)["mean"] == 0.5
    got = _interval([2.0, 4.0, 6.0], False)
    assert got["mean"] == pytest.approx(4.0) and got["low"] < 4.0 < got["high"]


def test_the_summary_sums_and_averages_over_scenarios() -> None:
    from etsearch.experiments.policy_benchmark import policies_summary

    def row(scenario: str, policy: str, final: float, oracle: float, viol: float) -> dict:
        cell = lambda v: {"mean": v, "low": v, "high": v}  # noqa: E731
        return {
            "scenario": scenario,
            "policy": policy,
            "runs": 20,
            "final_regret": cell(final),
            "oracle_regret": cell(oracle),
            "budget_violations": cell(0.0),
            "return_violations": cell(viol),
            "decision_ms": cell(3.0 if scenario == "a" else 7.0),
        }

    result = {
        "policies": ["p", "q"],
        "rows": [
            row("a", "p", 1.0, 0.5, 0.0),
            row("b", "p", 3.0, 1.5, 0.05),
            row("a", "q", 2, 2, 0),
        ],
    }
    p, q = policies_summary(result)
    assert p["sum_final_regret"] == 4.0 and p["sum_oracle_regret"] == 2.0
    assert p["mean_oracle_regret"] == 1.0 and p["return_violations"] == 1
    assert p["max_decision_ms"] == 7.0 and q["mean_oracle_regret"] == 2.0
    # rows without the energy metrics or the per-seed regrets (an older file): None, not a crash
    assert p["mean_energy_after_best_J"] is None and p["paired_vs_paper"] is None


@pytest.mark.parametrize(
    ("energy", "frame_J", "moves"), [(30.0, None, True), (30.0, 1.0, False), (40.0, 1.0, True)]
)
def test_the_final_move_pays_the_target_s_own_frames(
    energy: float, frame_J: float | None, moves: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Home (node 0, N = 30) and a target its posterior prefers (node 1, measured N = 40, as under
    # noise): 12 J there and 12 J back. The energy given keeps home's 30 frames back; ending at
    # the target takes 40, 10 J more at 1 J a frame, which leaves 20 J against the 24 J the way
    # there and back needs. Without frame energy (the paper's accounting) 24 J of 30 J suffice.
    p = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.04, 0.0, 0.0]])
    policy = _policy(p, noise=0.15)
    if frame_J is not None:
        policy.frame_energy_J = np.full(3, frame_J)
    policy.observe(0, 30.0)
    policy.observe(1, 40.0)
    monkeypatch.setattr(policy, "_incumbent", lambda mean: 1)
    decision = policy.finish(0, energy)
    assert decision.next_node == (1 if moves else 0)
    assert policy.extra_observation_J(1) == (0.0 if frame_J is None else 10.0)
