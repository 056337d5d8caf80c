"""paper_adaptive: K_est by leave-one-out error, K_sd by calibration of the residuals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from etsearch import load_scenario, scenario_path
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.search.adaptive import AdaptivePaperPolicy, leave_one_out
from etsearch.search.baselines import make_policy
from etsearch.search.loop import run_search, setup_search
from etsearch.search.policy import idw_estimate


def test_leave_one_out_is_eq_4_without_the_node() -> None:
    rng = np.random.default_rng(0)
    pos = rng.uniform(0.0, 1.0, (8, 3))
    vals = rng.uniform(4.0, 60.0, 8)
    est, nearest = leave_one_out(pos, vals, 5.0)
    for i in range(8):
        others = [j for j in range(8) if j != i]
        ref, dref = idw_estimate(
            np.vstack([pos[others], pos[i]]), list(range(7)), vals[others], 5.0, targets=[7]
        )
        assert est[i] == pytest.approx(ref[0], rel=1e-12)
        assert nearest[i] == pytest.approx(dref[0], rel=1e-12)


def _policy(field) -> AdaptivePaperPolicy:  # type: ignore[no-untyped-def]
    """A 1-D line of 41 nodes 1 cm apart, every move 1 J; 12 measured from ``field``."""
    x = 0.01 * np.arange(41.0)
    positions = np.column_stack([x, np.zeros(41), np.zeros(41)])
    rows = EnergyRows(model=None, configurations=np.zeros((41, 6)), matrix=np.ones((41, 41)))  # type: ignore[arg-type]
    policy = AdaptivePaperPolicy(
        positions=positions, rows=rows, e_threshold=0.0, k_est=5.0, k_sd=50.0
    )
    for node in range(0, 41, 4)[:12]:
        policy.observe(node, float(field(x[node])))
    return policy


def test_k_sd_follows_the_roughness_of_the_field() -> None:
    """K_sd is the residuals' spread per metre: a field twice as steep gives twice the K_sd, and
    a constant field gives the floor (the check can fail: a K_sd of the configured 50 would
    not follow the field)."""
    gentle = _policy(lambda x: 10.0 + 20.0 * x)
    steep = _policy(lambda x: 10.0 + 40.0 * x)
    flat = _policy(lambda x: 10.0)
    k1, s1 = gentle.adapt()
    k2, s2 = steep.adapt()
    _, s0 = flat.adapt()
    assert s0 == gentle.k_sd_min
    assert s2 == pytest.approx(2.0 * s1, rel=0.15)
    assert 1.0 <= k1 <= 90.0 and k1 in gentle.k_est_choices and k2 in steep.k_est_choices
    assert gentle.chosen[-1] == (11, k1, s1)


def test_k_est_is_the_least_leave_one_out_error() -> None:
    policy = _policy(lambda x: 10.0 + 30.0 * math.sin(12.0 * x) ** 2)
    k, _ = policy.adapt()
    nodes = np.fromiter(policy.explored, dtype=np.int64)
    vals = np.fromiter(policy.explored.values(), dtype=float)
    errors = {}
    for choice in policy.k_est_choices:
        est, _ = leave_one_out(policy.positions[nodes], vals, choice)
        errors[choice] = math.sqrt(float(np.mean((np.log(est) - np.log(vals)) ** 2)))
    assert errors[k] == min(errors.values())


def test_too_few_measurements_keep_the_configured_values() -> None:
    policy = _policy(lambda x: 10.0 + 20.0 * x)
    for node in list(policy.explored)[5:]:
        del policy.explored[node]
    assert policy.adapt() == (5.0, 50.0) and not policy.chosen


def test_paper_adaptive_runs_by_name_and_is_deterministic() -> None:
    scenario = load_scenario(
        scenario_path("paper_fig22"),
        ["space.grid_resolution=0.06", "policy.name=paper_adaptive", "energy.e_bound=4e3"],
    )
    setup = setup_search(scenario)
    a = run_search(scenario, setup=setup).to_dict()
    b = run_search(scenario, setup=setup).to_dict()
    assert a == b and a["parameters"]["policy"] == "paper_adaptive"
    policy = make_policy(
        "paper_adaptive",
        positions=setup.positions,
        rows=setup.rows,
        e_threshold=0.0,
        rng=np.random.default_rng(0),
    )
    assert isinstance(policy, AdaptivePaperPolicy)
