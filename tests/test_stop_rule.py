"""The stop rule: stop once no move is expected to save frames worth its energy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from etsearch import ScenarioError, load_scenario, scenario_path
from etsearch.choices import StopReason
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.search.improvement import log_improvement
from etsearch.search.loop import run_search, setup_search
from etsearch.search.policy import PaperPolicy, idw_estimate
from etsearch.search.stop_rule import StopRule

SMALL = ["space.grid_resolution=0.06", "policy.return_reserve=always"]


def _line() -> PaperPolicy:
    """Five nodes 0.1 m apart on a line; a move costs 10 J per step; nodes 0 and 4 measured."""
    positions = np.column_stack([0.1 * np.arange(5.0), np.zeros(5), np.zeros(5)])
    matrix = np.array([[10.0 * abs(i - j) for j in range(5)] for i in range(5)])
    rows = EnergyRows(model=None, configurations=np.zeros((5, 6)), matrix=matrix)  # type: ignore[arg-type]
    policy = PaperPolicy(positions=positions, rows=rows, e_threshold=0.0, k_est=2.0, k_sd=50.0)
    policy.observe(0, 20.0)
    policy.observe(4, 10.0)
    return policy


def test_the_rule_weighs_the_expected_frames_against_the_detour() -> None:
    """By hand: from node 4 (home), node 3's detour is 2 × 10 J and its EI the closed form's; a
    frame value just above detour / EI goes on, just below stops."""
    policy = _line()
    cand = np.array([1, 2, 3])
    est, nearest = idw_estimate(policy.positions, [0, 4], [20.0, 10.0], 2.0, targets=cand)
    ei = np.exp(log_improvement(est, 50.0 * nearest, 10.0))
    detour = 2.0 * 10.0 * (4 - cand)  # out and back from node 4
    np.testing.assert_allclose(policy.expected_reduction(cand), ei, rtol=1e-12)
    threshold = float(np.min(detour / ei))  # the best candidate's break-even frame value
    go = StopRule(threshold * 1.01).check(policy, 4, 1000.0)
    stop = StopRule(threshold * 0.99).check(policy, 4, 1000.0)
    assert go.go_on and not stop.go_on and go.node == stop.node
    assert go.detour_J == pytest.approx(detour[list(cand).index(go.node)])
    assert go.gain_frames == pytest.approx(ei[list(cand).index(go.node)])
    assert stop.net_J < 0.0 < go.net_J
    off = StopRule(math.inf)
    assert not off.enabled and off.check(policy, 4, 1000.0).go_on


def test_nothing_left_to_explore_is_a_stop() -> None:
    policy = _line()
    for node in (1, 2, 3):
        policy.observe(node, 15.0)
    check = StopRule(1e6).check(policy, 4, 1000.0)
    assert (check.go_on, check.node, check.net_J) == (False, -1, -math.inf)


@pytest.fixture(scope="module")
def setup():
    return setup_search(load_scenario(scenario_path("paper_fig22"), SMALL))


def _run(setup, value: str, seed: int = 0):
    scenario = load_scenario(
        scenario_path("paper_fig22"), [*SMALL, f"policy.frame_value_J={value}", f"seed={seed}"]
    )
    return run_search(scenario, setup=setup)


def test_a_high_frame_value_stops_later_and_off_never_stops_early(setup) -> None:
    off = _run(setup, "null")
    assert not off.stopped_early and off.energy_saved_J == 0.0
    assert off.stop_reason != StopReason.NOT_WORTH_ENERGY
    assert _run(setup, ".inf").to_dict() == off.to_dict()  # .inf is off too
    runs = {v: _run(setup, v) for v in ("auto", "300", "3000")}
    for run in runs.values():
        assert run.stopped_early and run.stop_reason == StopReason.NOT_WORTH_ENERGY
        assert run.energy_saved_J == pytest.approx(run.energy_budget_J - run.energy_used_J)
        assert run.energy_used_J < off.energy_used_J
        assert run.to_dict()["stopped_early"] is True
    # the more a frame is worth, the longer the search goes on
    assert runs["auto"].iterations <= runs["300"].iterations <= runs["3000"].iterations
    assert runs["auto"].energy_used_J < runs["3000"].energy_used_J


@pytest.mark.parametrize("value", ["0", "-5", ".nan", "fast"])
def test_a_bad_frame_value_names_the_field(value: str) -> None:
    with pytest.raises(ScenarioError, match=r"policy\.frame_value_J"):
        load_scenario(scenario_path("paper"), [f"policy.frame_value_J={value}"])


def test_the_paper_experiments_keep_the_rule_off() -> None:
    for name in ("paper_fig22", "paper_fig22_table_a4", "paper"):
        assert load_scenario(scenario_path(name)).policy.frame_value_J is None
