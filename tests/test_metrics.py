"""The headline metrics, each against a hand-computed case (intervals against scipy).

Each test is written so that the mutations a review found passing every test break it: the
stranded metric forced to False, ``reached_global_min``'s tolerance ×10, the sweep's
``reached_fraction`` divided by n + 1, the 95 % intervals with z = 0.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

from etsearch import scenario_path
from etsearch.config.scenario import load_scenario
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.experiments.policy_benchmark import _interval, run_metrics
from etsearch.experiments.sweep import SweepRow
from etsearch.search.loop import run_search, setup_search

FIG22 = str(scenario_path("paper_fig22"))

#: Four nodes; E[i, j] = 10 |i - j| J.
MATRIX = np.array([[10.0 * abs(i - j) for j in range(4)] for i in range(4)])


def _rows() -> EnergyRows:
    return EnergyRows(model=None, configurations=np.zeros((4, 6)), matrix=MATRIX)  # type: ignore[arg-type]


def _result(path: list[tuple[int, float]], used: float, budget: float = 100.0) -> SimpleNamespace:
    """A run's result as run_metrics reads it: visits (node, measured N) and energies in [J]."""
    final = path[-1][0]
    return SimpleNamespace(
        path=[SimpleNamespace(index=i, N=n, measured=True) for i, n in path],
        energy_budget_J=budget,
        energy_used_J=used,
        final_node=final,
        final_N=path[-1][1],
        regret_N=0.0,
        final_true_N=float(TRUE_N[final]),
        global_min_N=1.0,
        reached_global_min=False,
        iterations=len(path) - 1,
        energy_to_best_J=0.0,
        energy_after_best_J=used,
    )


@pytest.fixture(scope="module")
def scenario():  # type: ignore[no-untyped-def]
    return load_scenario(FIG22, ["energy.e_bound=100", "energy.e_threshold=30"])


TRUE_N = np.array([5.0, 2.0, 7.0, 1.0])


def test_stranded_means_ended_away_from_the_best_measured_node(scenario) -> None:  # type: ignore[no-untyped-def]
    # visited 1 (N = 2), then 2 (N = 7); ends at 2 with 20 J left and node 1 (better) 10 J away:
    # stranded (not at its best), but no return violation (it could still go back)
    m = run_metrics(scenario, _result([(1, 2.0), (2, 7.0)], used=80.0), _rows(), TRUE_N)
    assert m.stranded_runs == 1.0 and m.return_violations == 0.0
    at_best = run_metrics(scenario, _result([(2, 7.0), (1, 2.0)], used=80.0), _rows(), TRUE_N)
    assert at_best.stranded_runs == 0.0 and at_best.return_violations == 0.0


def test_a_return_violation_is_a_best_node_out_of_reach(scenario) -> None:  # type: ignore[no-untyped-def]
    # visited 3 (N = 2), 0 (N = 9), 1 (N = 4); ends at 1 with 5 J: node 3 costs 20 J (also by
    # way of node 2: 10 + 10 J): it cannot go back
    far = run_metrics(scenario, _result([(3, 2.0), (0, 9.0), (1, 4.0)], used=95.0), _rows(), TRUE_N)
    assert far.return_violations == 1.0 and far.stranded_runs == 1.0
    # with 20 J left it can, exactly (the tolerance is relative, 1e-9)
    just = run_metrics(
        scenario, _result([(3, 2.0), (0, 9.0), (1, 4.0)], used=80.0), _rows(), TRUE_N
    )
    assert just.return_violations == 0.0
    # ties in measured N go to the lower index (as the policies resolve them): node 1, here
    tie = run_metrics(scenario, _result([(2, 3.0), (1, 3.0)], used=95.0), _rows(), TRUE_N)
    assert tie.stranded_runs == 0.0 and tie.return_violations == 0.0


def test_oracle_regret_is_final_true_n_minus_the_oracles(scenario) -> None:  # type: ignore[no-untyped-def]
    # from node 1 with 100 J the oracle reaches node 3 (true N 1, 20 J): regret = final - 1
    m = run_metrics(scenario, _result([(1, 2.0), (2, 7.0)], used=80.0), _rows(), TRUE_N)
    assert m.oracle_regret == TRUE_N[2] - 1.0
    # with only 5 J from node 1 nothing else is reachable: the oracle ends at the start
    poor = run_metrics(scenario, _result([(1, 2.0)], used=0.0, budget=5.0), _rows(), TRUE_N)
    assert poor.oracle_regret == 0.0


def test_budget_violations_best_regret_and_images(scenario) -> None:  # type: ignore[no-untyped-def]
    over = run_metrics(scenario, _result([(1, 2.0), (2, 7.5)], used=100.5), _rows(), TRUE_N)
    assert over.budget_violations == 1.0
    exact = run_metrics(scenario, _result([(1, 2.0), (2, 7.5)], used=100.0), _rows(), TRUE_N)
    assert exact.budget_violations == 0.0
    assert exact.best_regret == 2.0 - 1.0  # best visited true N (node 1) minus the minimum
    assert exact.images_total == 2 + math.ceil(7.5)


def test_reached_global_min_uses_the_tolerance_exactly() -> None:
    sc = load_scenario(FIG22, ["space.grid_resolution=0.07", "noise.global_min_tolerance=0.05"])
    setup = setup_search(sc)
    final = run_search(sc, setup=setup).final_node
    other = (final + 1) % setup.positions.shape[0]
    for at_final, reached in ((1.04, True), (1.05, True), (1.06, False), (1.5, False)):
        true_n = np.full(setup.positions.shape[0], 100.0)
        true_n[other] = 1.0  # the global minimum
        true_n[final] = at_final
        result = run_search(sc, setup=setup, true_n=true_n)
        assert result.final_node == final  # the truth only scores the run
        assert result.reached_global_min is reached, at_final
        assert result.regret_N == pytest.approx(at_final - 1.0)


def test_the_sweep_reached_fraction_is_reached_over_runs() -> None:
    runs = [
        {
            "iterations": it,
            "avg_dis_new_m": 0.1,
            "reached_global_min": reached,
            "ended_at_best_explored": True,
            "explored_nodes": 5,
            "energy_used_J": 10.0,
            "stop_reason": "converged",
        }
        for it, reached in ((3, True), (5, False), (7, True))
    ]
    row = SweepRow.from_runs({"policy.k_sd": 5.0}, runs)
    assert row.runs == 3
    assert row.reached_fraction == pytest.approx(2 / 3)
    assert row.iterations == pytest.approx(5.0)
    assert row.to_dict()["reached_fraction"] == pytest.approx(2 / 3)


@pytest.mark.parametrize(("k", "n"), [(0, 20), (1, 20), (13, 20), (20, 20), (3, 7)])
def test_fraction_intervals_are_wilson_intervals(k: int, n: int) -> None:
    got = _interval([1.0] * k + [0.0] * (n - k), fraction=True)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert got["mean"] == pytest.approx(k / n)
    assert got["low"] == pytest.approx(ci.low, abs=1e-12)
    assert got["high"] == pytest.approx(ci.high, abs=1e-12)


def test_mean_intervals_are_student_t_intervals() -> None:
    x = np.random.default_rng(3).normal(10.0, 2.0, size=20)
    got = _interval(list(x), fraction=False)
    low, high = stats.t.interval(0.95, x.size - 1, loc=x.mean(), scale=stats.sem(x))
    assert got["mean"] == pytest.approx(x.mean())
    assert got["low"] == pytest.approx(low, rel=1e-12)
    assert got["high"] == pytest.approx(high, rel=1e-12)
    one = _interval([4.0], fraction=False)  # one run: no spread to speak of
    assert one == {"mean": 4.0, "low": 4.0, "high": 4.0}
