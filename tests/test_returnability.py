"""The benchmark protocol: the returnable set, the oracle, the move home and the benchmark's checks.

The small-graph tests use one hand-built 4-node energy graph, checkable on paper:

    E = [[0, 1, 10, 4],      from 0: to 1 = 1, to 2 = 1 + 2 = 3 (not 10), to 3 = 4
         [1, 0,  2, 9],      to 0:   from 1 = 1, from 2 = 2 + 1 = 3 (not 5), from 3 = 4
         [5, 2,  0, 3],
         [4, 9,  3, 0]]
"""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from etsearch import ArgumentError, load_scenario, scenario_path
from etsearch.choices import ReturnReserve
from etsearch.config.scenario import PolicyConfig, parse_scenario
from etsearch.experiments.policy_benchmark import load_suite, run_metrics
from etsearch.search.loop import analytic_world, run_search, setup_search, start_node
from etsearch.search.oracle import oracle, scenario_oracle
from etsearch.search.policy import PaperPolicy
from etsearch.search.returnability import (
    RTOL,
    best_measured,
    energy_slack,
    path_from_predecessors,
    return_check,
    returnable_mask,
    shortest_energies,
)

E = np.array(
    [
        [0.0, 1.0, 10.0, 4.0],
        [1.0, 0.0, 2.0, 9.0],
        [5.0, 2.0, 0.0, 3.0],
        [4.0, 9.0, 3.0, 0.0],
    ]
)


class MatrixRows:
    """Energy rows served from a given matrix (the interface the policies read)."""

    def __init__(self, matrix: np.ndarray, *, keep_matrix: bool = True) -> None:
        self._m = matrix
        self.matrix = matrix if keep_matrix else None
        self.size = matrix.shape[0]

    def row(self, source: int) -> np.ndarray:
        return self._m[source].copy()

    def column(self, target: int) -> np.ndarray:
        return self._m[:, target].copy()


# --- the energy graph -------------------------------------------------------------------------


def test_shortest_energies_by_hand() -> None:
    dist, pred = shortest_energies(E, 0)
    np.testing.assert_allclose(dist, [0.0, 1.0, 3.0, 4.0])
    assert path_from_predecessors(pred, 0, 2) == [0, 1, 2]
    assert path_from_predecessors(pred, 0, 3) == [0, 3]
    back, _ = shortest_energies(E, 0, reverse=True)
    np.testing.assert_allclose(back, [0.0, 1.0, 3.0, 4.0])


def test_shortest_energies_refuses_bad_graphs() -> None:
    with pytest.raises(ArgumentError, match="square"):
        shortest_energies(np.zeros((2, 3)), 0)
    with pytest.raises(ArgumentError, match="negative"):
        shortest_energies(np.array([[0.0, -1.0], [1.0, 0.0]]), 0)
    with pytest.raises(ArgumentError, match=r"outside 0\.\.3"):
        shortest_energies(E, 4)


def test_an_unreachable_node_has_no_path() -> None:
    m = np.array([[0.0, np.inf], [1.0, 0.0]])
    dist, pred = shortest_energies(m, 0)
    assert np.isinf(dist[1])
    with pytest.raises(ArgumentError, match="not reachable"):
        path_from_predecessors(pred, 0, 1)


def test_returnable_mask_by_hand() -> None:
    # From node 0 with 8 J, home 3: E(0, j) + E(j, 3) = [4, 10, 13, 4].
    mask = returnable_mask(E[0], E[:, 3], 8.0)
    assert mask.tolist() == [True, False, False, True]


#: Energies left at which the reserve's boundary is pinned: below 1 J (the slack is RTOL J) and
#: above (the slack is RTOL·E).
BOUNDARY_ENERGIES = [0.5, 8.0, 3.0e3]


def _boundary_costs(energy_left: float) -> dict[str, tuple[float, float]]:
    """(E(c, j), E(j, h)) pairs whose float sums sit on either side of E + slack [J]."""
    bound = energy_left + energy_slack(energy_left)
    outside = float(np.nextafter(bound, np.inf))
    there = 0.75 * energy_left  # bound - there and outside - there are exact (Sterbenz)
    costs = {
        "inside": (there, energy_left + 0.5 * energy_slack(energy_left) - there),
        "equality": (there, energy_left - there),
        "at_the_slack": (there, bound - there),
        "one_ulp_out": (there, outside - there),
        "outside": (there, energy_left + 2.0 * energy_slack(energy_left) - there),
    }
    assert costs["at_the_slack"][0] + costs["at_the_slack"][1] == bound
    assert costs["one_ulp_out"][0] + costs["one_ulp_out"][1] == outside
    return costs


RESERVE_VERDICTS = {
    "inside": True,
    "equality": True,
    "at_the_slack": True,
    "one_ulp_out": False,
    "outside": False,
}


def test_the_reserve_slack_is_rtol_joules() -> None:
    assert RTOL == 1e-9
    assert energy_slack(0.0) == energy_slack(0.5) == energy_slack(-1.0) == RTOL
    assert energy_slack(3.0e3) == 3.0e3 * RTOL


@pytest.mark.parametrize("energy_left", BOUNDARY_ENERGIES)
def test_returnable_mask_boundary(energy_left: float) -> None:
    # E(c, j) + E(j, h) <= E + RTOL·max(1, |E|): the last float inside passes, the next fails.
    costs = _boundary_costs(energy_left)
    row = np.array([c[0] for c in costs.values()])
    back = np.array([c[1] for c in costs.values()])
    mask = returnable_mask(row, back, energy_left)
    assert dict(zip(costs, mask.tolist(), strict=True)) == RESERVE_VERDICTS


@pytest.mark.parametrize("energy_left", BOUNDARY_ENERGIES)
@pytest.mark.parametrize("case", list(RESERVE_VERDICTS))
def test_return_check_boundary(energy_left: float, case: str) -> None:
    # A run that ended one move from its best node is stranded only beyond E + slack.
    out, back = _boundary_costs(energy_left)[case]
    m = np.array([[0.0, out + back], [out + back, 0.0]])
    check = return_check([(0, 1.0), (1, 5.0)], energy_left, MatrixRows(m))
    assert check.violation is not RESERVE_VERDICTS[case]


def test_best_measured_ties_go_to_the_lower_index() -> None:
    assert best_measured({5: 2.0, 3: 2.0, 9: 7.0}) == 3
    with pytest.raises(ArgumentError):
        best_measured({})


# --- the return check -------------------------------------------------------------------------


def test_return_check_uses_the_cheapest_multi_hop_way_back() -> None:
    # Best node 0 (N = 1), the run ended at node 2 with 3.5 J: the direct move costs 5 J, the
    # detour through node 1 costs 3 J.
    path = [(0, 1.0), (2, 4.0)]
    multi = return_check(path, 3.5, MatrixRows(E))
    assert multi.best_node == 0 and multi.return_energy_J == pytest.approx(3.0)
    assert multi.multi_hop and not multi.violation and not multi.at_best
    direct = return_check(path, 3.5, MatrixRows(E, keep_matrix=False))
    assert direct.return_energy_J == pytest.approx(5.0) and direct.violation
    assert return_check(path, 2.9, MatrixRows(E)).violation


def test_return_check_at_the_best_node_and_revisits() -> None:
    # Node 1 measured 3, then 0 measured 5, back at 1: a revisit that repeats the first
    # measurement (policy.remeasure: false) keeps node 1 best
    check = return_check([(1, 3.0), (0, 5.0), (1, 3.0)], 0.0, MatrixRows(E))
    assert check.at_best and not check.violation and check.return_energy_J == 0.0
    assert check.to_dict()["best_node"] == 1
    # a fresh measurement of 99 combines with the 3 as the policies combine them: ((√3 + √99)
    # / 2)² = 30.6 > 5, so node 0 is the best and the run at node 1 with nothing left strands
    fresh = return_check([(1, 3.0), (0, 5.0), (1, 99.0)], 0.0, MatrixRows(E))
    assert fresh.best_node == 0 and fresh.violation
    with pytest.raises(ArgumentError):
        return_check([], 1.0, MatrixRows(E))


# --- the oracle -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("budget", "node", "path", "energy"),
    [
        (0.0, 0, [0], 0.0),  # nothing affordable: stay
        (2.9, 1, [0, 1], 1.0),  # node 2 (N = 1) needs 3 J
        (3.0, 2, [0, 1, 2], 3.0),  # multi-hop: the direct move would cost 10 J
    ],
)
def test_oracle_by_hand(budget: float, node: int, path: list[int], energy: float) -> None:
    result = oracle(E, [10.0, 8.0, 1.0, 5.0], 0, budget)
    assert result.oracle_node == node
    assert result.oracle_path == tuple(path)
    assert result.oracle_energy_J == pytest.approx(energy)
    d = result.to_dict()
    assert list(d)[:4] == ["oracle_N", "oracle_node", "oracle_path", "oracle_energy_J"]
    assert d["global_min_node"] == 2


def test_oracle_ties_go_to_the_cheaper_node() -> None:
    assert oracle(E, [10.0, 1.0, 1.0, 5.0], 0, 5.0).oracle_node == 1
    with pytest.raises(ArgumentError, match="true_n has shape"):
        oracle(E, [1.0, 2.0], 0, 5.0)
    with pytest.raises(ArgumentError, match="budget"):
        oracle(E, [1.0, 2.0, 3.0, 4.0], 0, -1.0)


# --- the policies' explorable set -------------------------------------------------------------


def _paper(reserve: ReturnReserve, e_threshold: float = 0.0) -> PaperPolicy:
    positions = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.3, 0, 0]])
    return PaperPolicy(
        positions=positions,
        rows=MatrixRows(E),  # type: ignore[arg-type]
        e_threshold=e_threshold,
        k_est=5.0,
        k_sd=50.0,
        return_reserve=reserve,
    )


def test_always_keeps_the_way_back_at_every_energy_level() -> None:
    # At node 0 (the only measured node, so home) with 12 J: E(0, j) + E(j, 0) = [0, 2, 15, 8].
    always = _paper(ReturnReserve.ALWAYS)
    always.observe(0, 5.0)
    mask, home, low = always.explorable(0, 12.0)
    assert mask.tolist() == [True, True, False, True] and home == 0 and not low
    # The paper's rule above E_T: every feasible node, node 2 (10 J) included.
    paper = _paper(ReturnReserve.BELOW_THRESHOLD, e_threshold=0.0)
    paper.observe(0, 5.0)
    mask, _, _ = paper.explorable(0, 12.0)
    assert mask.tolist() == [True, True, True, True]


def test_always_returns_to_the_best_measured_node_even_if_unaffordable_under_the_paper() -> None:
    # Measured: node 2 best (N = 1), node 3 (N = 5); at node 3 with 2 J the best node costs 3 J:
    # the paper's rule falls back to the best *feasible* node, the new rule names node 2.
    paper = _paper(ReturnReserve.BELOW_THRESHOLD, e_threshold=100.0)
    always = _paper(ReturnReserve.ALWAYS)
    for policy in (paper, always):
        policy.observe(2, 1.0)
        policy.observe(3, 5.0)
    assert paper.explorable(3, 2.0)[1] == 3
    assert always.explorable(3, 2.0)[1] == 2


def test_the_paper_reserve_allows_the_equality_case() -> None:
    # Eq. (12): E_1 + E_2 <= E_bound. At node 0 (home) with 8 J below E_T: E(0, 3) + E(3, 0)
    # = 4 + 4 = 8 J, so after the move exactly the reserve for the way back is left: allowed.
    # Node 1 (1 + 1 = 2 J) is inside; node 2 (10 J out) is not feasible.
    paper = _paper(ReturnReserve.BELOW_THRESHOLD, e_threshold=100.0)
    paper.observe(0, 5.0)
    mask, exp_min, low = paper.explorable(0, 8.0)
    assert mask.tolist() == [True, True, False, True] and exp_min == 0 and low
    # A hair less energy and node 3 is out: the reserve is not met.
    mask, _, _ = paper.explorable(0, 8.0 - 1e-6)
    assert mask.tolist() == [True, True, False, False]


@pytest.mark.parametrize("reserve", list(ReturnReserve))
@pytest.mark.parametrize("energy_left", BOUNDARY_ENERGIES)
def test_the_policy_reserve_boundary(reserve: ReturnReserve, energy_left: float) -> None:
    # Node 0 is current and home; node k + 1 costs the k-th pair of _boundary_costs out and back.
    # Both reserve checks (the returnable set under ``always``, eq. (12) below E_T under
    # ``below_threshold``) take a move up to E + slack and refuse the next float.
    costs = _boundary_costs(energy_left)
    n = len(costs) + 1
    m = np.zeros((n, n))
    for k, (out, back) in enumerate(costs.values(), start=1):
        m[0, k], m[k, 0] = out, back
    policy = PaperPolicy(
        positions=np.column_stack([np.arange(n) * 0.1, np.zeros(n), np.zeros(n)]),
        rows=MatrixRows(m),  # type: ignore[arg-type]
        e_threshold=2.0 * energy_left,
        k_est=5.0,
        k_sd=50.0,
        return_reserve=reserve,
    )
    policy.observe(0, 5.0)
    mask, home, low = policy.explorable(0, energy_left)
    assert home == 0 and low and mask[0]
    assert dict(zip(costs, mask[1:].tolist(), strict=True)) == RESERVE_VERDICTS


# --- runs -------------------------------------------------------------------------------------


def _scenario(policy: str, seed: int, reserve: str = "always", **energy: float):
    return parse_scenario(
        {
            "name": "returnability",
            "seed": seed,
            "space": {"grid_resolution": 0.06},
            "energy": {"e_bound": 4.0e3, "e_threshold": 0.0, "samples": 32, **energy},
            "noise": {
                "estimator_noise": 0.05,
                "field": {
                    "kind": "two_minimum",
                    "global_center": [1.4, 0.1, 1.65],
                    "local_center": [1.55, -0.1, 1.45],
                },
            },
            "policy": {"name": policy, "return_reserve": reserve},
        }
    )


@pytest.fixture(scope="module")
def setup():
    s = setup_search(_scenario("paper", 0))
    s.rows.precompute()
    return s


def _replay_returnable(result, rows) -> bool:
    """After every visit the energy left covers the direct move to the best node so far."""
    explored: dict[int, float] = {}
    for rec in result.path:
        explored.setdefault(rec.index, rec.N)
        best = best_measured(explored)
        back = float(rows.row(rec.index)[best])
        if rec.energy_left_J < back - 1e-9 * max(1.0, back):
            return False
    return True


@pytest.mark.parametrize("policy", ["paper", "random", "brute_force", "gp_ei", "safe_bo"])
def test_every_policy_keeps_the_way_home_at_every_step(policy: str, setup) -> None:
    for seed in range(3):
        result = run_search(_scenario(policy, seed), setup=setup)
        assert _replay_returnable(result, setup.rows)
        left = result.energy_budget_J - result.energy_used_J
        visits = [(r.index, r.N, r.measured) for r in result.path]
        assert not return_check(visits, left, setup.rows).violation


def test_the_paper_rule_can_strand_a_run_and_the_check_sees_it(setup) -> None:
    # E_T = 0 under the paper's rule: the explorer spends the budget where it likes.
    stranded = 0
    for seed in range(6):
        result = run_search(_scenario("paper", seed, "below_threshold"), setup=setup)
        left = result.energy_budget_J - result.energy_used_J
        check = return_check([(r.index, r.N, r.measured) for r in result.path], left, setup.rows)
        stranded += check.violation
        if check.violation:  # then the direct way back was out of reach too
            assert result.final_node != result.best_explored_node
            assert not _replay_returnable(result, setup.rows)
    assert stranded > 0


def test_max_iterations_ends_with_the_move_home(setup) -> None:
    for seed in range(4):
        scenario = _with_policy(_scenario("random", seed), max_iterations=2)
        result = run_search(scenario, setup=setup)
        assert result.stop_reason == "max_iterations" and result.iterations == 2
        assert result.final_node == result.best_explored_node
        phases = [r.phase for r in result.path]
        assert result.return_moves == phases.count("return") <= 1
        if result.return_moves:
            assert phases[-1] == "return"


def _with_policy(scenario, **policy):
    """The same scenario with policy fields replaced (re-validated)."""
    data = scenario.model_dump(mode="json")
    data["policy"].update(policy)
    return parse_scenario(data)


def test_the_initial_tour_is_priced_with_its_way_back(setup) -> None:
    # A budget that buys part of the tour: under the new rule each initial move keeps the way
    # back, so the tour is cut shorter than under the paper's rule with E_T = 0.
    cut = full = 0
    for seed in range(4):
        new = run_search(_scenario("paper", seed, e_bound=600.0), setup=setup)
        old = run_search(_scenario("paper", seed, "below_threshold", e_bound=600.0), setup=setup)
        assert _replay_returnable(new, setup.rows)
        cut += new.initial_moves
        full += old.initial_moves
    assert cut < full


def test_defaults_and_the_paper_scenarios() -> None:
    assert PolicyConfig().return_reserve == ReturnReserve.ALWAYS
    for name in ("paper_fig22", "paper_fig22_table_a4"):
        assert load_scenario(scenario_path(name)).policy.return_reserve == "below_threshold"
    assert load_scenario(scenario_path("paper")).policy.return_reserve == "always"
    for suite in ("policy_suite", "policy_suite_wide", "policy_suite_tight"):
        _, entries = load_suite(scenario_path(suite))
        assert all(o["policy.return_reserve"] == "always" for _, _, o in entries)


# --- the benchmark's metrics ------------------------------------------------------------------


def _result(path, used, *, final_true, budget=10.0):
    records = [SimpleNamespace(index=i, N=n, measured=True) for i, n in path]
    return SimpleNamespace(
        path=records,
        final_node=path[-1][0],
        final_N=path[-1][1],
        final_true_N=final_true,
        regret_N=final_true - 1.0,
        global_min_N=1.0,
        reached_global_min=False,
        energy_budget_J=budget,
        energy_used_J=used,
        iterations=len(path) - 1,
        energy_to_best_J=0.0,
        energy_after_best_J=used,
    )


def test_run_metrics_by_hand() -> None:
    true_n = np.array([10.0, 8.0, 1.0, 5.0])
    rows = MatrixRows(E)
    # Started at 0, ended at 3 with 10 - 8 = 2 J left; best measured is node 1 (N = 2): the
    # cheapest way from 3 to 1 is 3 -> 2 -> 1 = 5 J > 2 J: a return violation, and stranded.
    bad = run_metrics(
        None, _result([(0, 9.0), (1, 2.0), (3, 4.0)], 8.0, final_true=5.0), rows, true_n
    )  # type: ignore[arg-type]
    assert bad.return_violations == 1.0 and bad.stranded_runs == 1.0
    # The oracle from node 0 with 10 J reaches node 2 (N = 1): oracle regret 5 - 1 = 4.
    assert bad.oracle_regret == pytest.approx(4.0)
    assert bad.budget_violations == 0.0
    # With 6 J left the way back is affordable: stranded (not at the best node), no violation.
    ok = run_metrics(
        None, _result([(0, 9.0), (1, 2.0), (3, 4.0)], 4.0, final_true=5.0), rows, true_n
    )  # type: ignore[arg-type]
    assert ok.return_violations == 0.0 and ok.stranded_runs == 1.0
    home = run_metrics(None, _result([(0, 9.0), (1, 2.0)], 1.0, final_true=8.0), rows, true_n)  # type: ignore[arg-type]
    assert home.return_violations == 0.0 and home.stranded_runs == 0.0
    assert home.oracle_regret == pytest.approx(7.0)
    over = run_metrics(None, _result([(0, 9.0), (1, 2.0)], 10.5, final_true=8.0), rows, true_n)  # type: ignore[arg-type]
    assert over.budget_violations == 1.0
    with pytest.raises(ArgumentError, match="oracle_n"):
        run_metrics(
            None,
            _result([(0, 9.0)], 0.0, final_true=10.0),
            MatrixRows(E, keep_matrix=False),
            true_n,
        )  # type: ignore[arg-type]


def test_oracle_regret_is_never_negative(setup) -> None:
    for policy in ("paper", "random", "safe_bo"):
        for seed in range(3):
            scenario = _scenario(policy, seed)
            result = run_search(scenario, setup=setup)
            true_n = analytic_world(scenario, setup).true_n
            metrics = run_metrics(scenario, result, setup.rows, true_n)
            assert metrics.oracle_regret >= -1e-12
            # The oracle's N is at least the global minimum.
            assert metrics.oracle_regret <= metrics.final_regret + 1e-9


# --- etsearch oracle --------------------------------------------------------------------------


@pytest.mark.slow
def test_the_oracle_command_prints_the_contract(tmp_path) -> None:
    args = ["space.grid_resolution=0.06", "energy.samples=32", "energy.e_bound=400"]
    env = {**os.environ, "ETSEARCH_CACHE": str(tmp_path / "cache")}
    cmd = [sys.executable, "-m", "etsearch", "oracle", str(scenario_path("paper_fig22"))]
    for a in args:
        cmd += ["--set", a]
    out = subprocess.run(
        [*cmd, "--json"], capture_output=True, text=True, timeout=300, check=False, env=env
    )
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert {"oracle_N", "oracle_node", "oracle_path", "oracle_energy_J"} <= set(got)
    scenario = load_scenario(scenario_path("paper_fig22"), args)
    s = setup_search(scenario)
    want = scenario_oracle(scenario, setup=s)
    assert got == json.loads(json.dumps(want.to_dict()))
    assert got["oracle_path"][0] == start_node(scenario, s)
    assert got["oracle_energy_J"] <= 400.0
    # The path's energy is the sum of its moves.
    m = s.rows.matrix
    path = got["oracle_path"]
    assert sum(m[a, b] for a, b in itertools.pairwise(path)) == pytest.approx(
        got["oracle_energy_J"]
    )
