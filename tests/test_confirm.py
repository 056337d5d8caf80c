"""paper_confirm: a new best node is measured again in place until it is confidently the best."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.stats import norm

from etsearch import scenario_path
from etsearch.config.scenario import Scenario, load_scenario
from etsearch.errors import PolicyError, SearchInterrupted
from etsearch.search import loop
from etsearch.search.checkpoint import CHECKPOINT_FILE, read_checkpoint
from etsearch.search.confirm import ConfirmingPaperPolicy, incorrect_selection
from etsearch.search.loop import SearchSetup, run_search, setup_search
from etsearch.search.policy import Decision
from etsearch.search.setup import frames_for
from helpers import StopAt, analytic_checkpoint_world

SMALL = ["space.grid_resolution=0.05", "energy.samples=32", "policy.return_reserve=always"]
NOISY = [*SMALL, "noise.estimator_noise=0.15"]


@pytest.fixture(scope="module")
def noisy() -> tuple[Scenario, SearchSetup]:
    scenario = load_scenario(
        scenario_path("paper_fig22"), [*NOISY, "policy.name=paper_confirm", "seed=2"]
    )
    return scenario, setup_search(scenario)


def test_the_probability_of_an_incorrect_selection() -> None:
    # ln 10 − ln 20 over 2·0.15·√2: Φ(−1.634) = 0.051
    assert incorrect_selection(10.0, 1, 20.0, 1, 0.15) == pytest.approx(norm.cdf(-1.6339), 1e-3)
    assert incorrect_selection(10.0, 1, 10.0, 3, 0.15) == pytest.approx(0.5)
    # four measurements halve the standard error of the best node's ln N
    s = 2 * 0.15 * math.sqrt(1 / 4 + 1)
    assert incorrect_selection(10.0, 4, 20.0, 1, 0.15) == pytest.approx(norm.cdf(math.log(0.5) / s))
    assert incorrect_selection(10.0, 1, 12.0, 1, 0.0) == 0.0
    assert incorrect_selection(12.0, 1, 10.0, 1, 0.0) == 1.0
    with pytest.raises(PolicyError, match="alpha"):
        ConfirmingPaperPolicy(
            positions=np.zeros((2, 3)), rows=None, e_threshold=0.0, k_est=5, k_sd=50, alpha=0.7
        )  # type: ignore[arg-type]


def test_without_estimator_noise_the_runs_are_the_papers() -> None:
    clean = [*SMALL, "noise.estimator_noise=0"]
    paper = load_scenario(scenario_path("paper_fig22"), [*clean, "policy.name=paper"])
    setup = setup_search(paper)
    confirm = load_scenario(scenario_path("paper_fig22"), [*clean, "policy.name=paper_confirm"])
    a, b = run_search(paper, setup=setup).to_dict(), run_search(confirm, setup=setup).to_dict()
    a.pop("parameters"), b.pop("parameters")
    assert a == b


def test_a_new_best_node_is_measured_again_for_one_frame_each(noisy: Any) -> None:
    scenario, setup = noisy
    result = run_search(scenario, setup=setup)
    path = result.path
    again = [i for i, rec in enumerate(path) if rec.phase == "remeasure"]
    assert again, "15 % noise: some new best node is measured again"
    for i in again:
        rec, before = path[i], path[i - 1]
        frame = setup.frame_J(rec.index)
        assert rec.index == before.index and rec.measured
        assert rec.move_energy_J == pytest.approx(frame) and rec.standstill_J == rec.move_energy_J
        assert before.energy_left_J - rec.energy_left_J == pytest.approx(frame)
    # each measurement in place: at the best node, unresolved (P > α), under ⌈N⌉ measurements
    seen: dict[int, list[float]] = {}
    for rec in path:
        if rec.phase == "remeasure":
            known = {i: float(np.mean(np.sqrt(v)) ** 2) for i, v in seen.items()}
            home = min(known, key=lambda i: (known[i], i))
            runner = min((i for i in known if i != home), key=lambda i: (known[i], i))
            k = len(seen[home])
            assert rec.index == home and k < frames_for(known[home])
            p = incorrect_selection(known[home], k, known[runner], len(seen[runner]), 0.15)
            assert p > 0.05
        if rec.measured:
            seen.setdefault(rec.index, []).append(rec.N)
    assert result.energy_used_J <= result.energy_budget_J
    assert run_search(scenario, setup=setup).to_dict() == result.to_dict()


def test_a_run_interrupted_after_a_measurement_in_place_resumes(noisy: Any, tmp_path: Path) -> None:
    scenario, setup = noisy
    reference = run_search(scenario, setup=setup)
    k = 1 + next(i for i, rec in enumerate(reference.path) if rec.phase == "remeasure")
    file = tmp_path / CHECKPOINT_FILE

    def world(resume: Any = None) -> Any:
        return analytic_checkpoint_world(scenario, setup, file, resume)

    first = world()
    with pytest.raises(SearchInterrupted):
        run_search(scenario, setup=setup, world=first, observer=StopAt(k))
    first.close()
    again = world(read_checkpoint(file))
    assert run_search(scenario, setup=setup, world=again).to_dict() == reference.to_dict()
    again.close()


def test_the_loop_refuses_a_measurement_away_from_the_camera(
    noisy: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    scenario, setup = noisy
    built = loop.scenario_policy

    def elsewhere(*args: Any, **kwargs: Any) -> Any:
        policy = built(*args, **kwargs)

        def decide(current: int, energy_left: float) -> Decision:
            return Decision(current + 1, 1.0, 1, 1, False, current, measure_again=True)

        policy.__dict__["decide"] = decide
        return policy

    monkeypatch.setattr(loop, "scenario_policy", elsewhere)
    with pytest.raises(PolicyError, match="only measure again the explored node the camera"):
        run_search(scenario, setup=setup)


def test_the_rule_measures_again_while_unresolved_and_stops_when_resolved(noisy: Any) -> None:
    scenario, setup = noisy

    def policy_with(values: dict[int, float]) -> Any:
        policy = loop.scenario_policy(
            scenario, setup.positions, setup.rows, np.random.default_rng(0), setup.frame_energies()
        )
        for node, n in values.items():
            policy.observe(node, n)
        return policy

    # P(10 is worse than 12) = Φ(ln(10/12) / (0.3 √2)) = 0.33 > α: measure again, at home only
    close = policy_with({0: 10.0, 1: 12.0})
    assert close.decide(0, 5e3).measure_again
    assert not close.decide(1, 5e3).measure_again
    # against 40 it is 0.0005 < α: the paper's decision
    clear = policy_with({0: 10.0, 1: 40.0})
    assert not clear.decide(0, 5e3).measure_again
    # either side of α = 0.05: P = 0.058 against 19.5, 0.040 against 21
    assert policy_with({0: 10.0, 1: 19.5}).decide(0, 5e3).measure_again
    assert not policy_with({0: 10.0, 1: 21.0}).decide(0, 5e3).measure_again
    # N = 1.5 averages 2 frames: a second measurement, not a third
    few = policy_with({0: 1.5, 1: 1.6})
    assert few.decide(0, 5e3).measure_again
    few.remeasured(0, 1.5)
    assert not few.decide(0, 5e3).measure_again
    # one frame must be affordable, and the way to the runner-up after it
    assert not close.decide(0, 0.5 * setup.frame_J(0)).measure_again
    assert not close.decide(0, 0.99 * float(setup.rows.row(0)[1])).measure_again
