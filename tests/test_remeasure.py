"""Re-measurement: a revisit measures again and the policy combines the measurements."""

from __future__ import annotations

import math

import numpy as np
import pytest

from etsearch import load_scenario, scenario_path
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.search.loop import run_search, setup_search
from etsearch.search.policy import PaperPolicy
from etsearch.search.returnability import return_check

SMALL = [
    "space.grid_resolution=0.06",
    "policy.return_reserve=always",
    "policy.name=random",
    "noise.estimator_noise=0.2",
]


def _policy() -> PaperPolicy:
    positions = np.column_stack([np.arange(3.0), np.zeros(3), np.zeros(3)])
    rows = EnergyRows(model=None, configurations=np.zeros((3, 6)), matrix=np.ones((3, 3)))  # type: ignore[arg-type]
    return PaperPolicy(positions=positions, rows=rows, e_threshold=0.0, k_est=5.0, k_sd=50.0)


def test_measurements_combine_as_the_mean_sigma() -> None:
    """N = 9 then 16 (σ̂ = 3 then 4): the node's N is 3.5² = 12.25; a third, 25: 4² = 16."""
    policy = _policy()
    policy.observe(1, 9.0)
    policy.observe(1, 100.0)  # observe keeps the first measurement
    assert policy.explored[1] == 9.0
    assert policy.remeasured(1, 16.0) == pytest.approx(12.25)
    assert policy.remeasured(1, 25.0) == pytest.approx(16.0)
    assert policy.explored[1] == pytest.approx(16.0)
    # fitness follows the latest measurement; a node never seen is simply observed
    policy.remeasured(1, 25.0, fit=False)
    assert 1 in policy.unfit
    policy.remeasured(1, 25.0)
    assert 1 not in policy.unfit
    assert policy.remeasured(2, 4.0) == 4.0 and policy.explored[2] == 4.0


@pytest.fixture(scope="module")
def setup():
    return setup_search(load_scenario(scenario_path("paper_fig22"), SMALL))


def _run(setup, remeasure: bool, seed: int):  # type: ignore[no-untyped-def]
    scenario = load_scenario(
        scenario_path("paper_fig22"),
        [*SMALL, f"policy.remeasure={str(remeasure).lower()}", f"seed={seed}"],
    )
    return run_search(scenario, setup=setup)


@pytest.mark.parametrize("seed", [12])
def test_a_revisit_measures_again_and_the_final_n_combines_them(setup, seed: int) -> None:
    """Under ``remeasure`` the revisit's record holds a fresh draw of the estimator noise and
    the final N is the combination of the node's records; without it the revisit repeats the
    first measurement (the check can fail: the two runs' records differ at the revisit)."""
    again = _run(setup, True, seed)
    seen: dict[int, list[float]] = {}
    fresh = 0
    for rec in again.path:
        if rec.index in seen and rec.measured:
            fresh += 1
            assert rec.N not in seen[rec.index]  # a fresh draw
        if rec.measured:
            seen.setdefault(rec.index, []).append(rec.N)
    assert fresh >= 1
    roots = [math.sqrt(n) for n in seen[again.final_node]]
    want = float(np.mean(roots)) ** 2 if len(roots) > 1 else roots[0] ** 2
    assert again.final_N == pytest.approx(want, rel=1e-12)
    visits = [(r.index, r.N, r.measured) for r in again.path]
    left = again.energy_budget_J - again.energy_used_J
    assert not return_check(visits, left, setup.rows).violation
    kept = _run(setup, False, seed)
    first: dict[int, float] = {}
    for rec in kept.path:
        if rec.index in first:
            assert first[rec.index] == rec.N
            assert not rec.measured
        first.setdefault(rec.index, rec.N)
    assert kept.final_N == first[kept.final_node]


def test_a_remeasurement_that_could_cost_the_way_home_is_not_taken(setup) -> None:
    """Seed 0 ends by revisiting its home with little energy left: a fresh measurement could
    make the runner-up the best node, out of reach, so the revisit measures nothing new."""
    run = _run(setup, True, 0)
    before = [{r.index for r in run.path[:i]} for i in range(len(run.path))]
    revisits = [rec for rec, seen in zip(run.path, before, strict=True) if rec.index in seen]
    assert revisits and not any(rec.measured for rec in revisits)
    assert run.final_N == next(rec.N for rec in run.path if rec.index == run.final_node)
    visits = [(r.index, r.N, r.measured) for r in run.path]
    left = run.energy_budget_J - run.energy_used_J
    assert not return_check(visits, left, setup.rows).violation


def test_the_paper_experiments_keep_the_first_measurement() -> None:
    for name in ("paper_fig22", "paper_fig22_table_a4"):
        assert load_scenario(scenario_path(name)).policy.remeasure is False
    assert load_scenario(scenario_path("paper")).policy.remeasure is True
