"""Policies from outside the package: an installed entry point and ``module:attribute``."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from etsearch.config.scenario import load_scenario
from etsearch.errors import PolicyError, ScenarioError
from etsearch.plugins import available_policies, check_policy_name
from etsearch.search.loop import run_search, setup_search
from etsearch.search.policy import BasePolicy, Decision
from etsearch.search.setup import SearchSetup

REPO = Path(__file__).resolve().parents[1]
COARSE = "space.grid_resolution=0.05"


@dataclass(kw_only=True)
class BudgetBreaker(BasePolicy):
    """Breaks the rules on purpose: the dearest move from wherever it is."""

    def decide(self, current: int, energy_left: float) -> Decision:
        row = self.rows.row(current)
        node = int(np.argmax(np.where(np.isfinite(row), row, -1.0)))
        return Decision(node, 0.0, 0, 0, False, self.home())


@pytest.fixture(scope="module")
def setup() -> SearchSetup:
    """The coarse grid's setup, whatever the policy."""
    return setup_search(load_scenario("paper_fig22", [COARSE]))


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The test distribution (tests/plugin_dist) built and installed into a folder of its own."""
    root = tmp_path_factory.mktemp("plugin")
    source = shutil.copytree(REPO / "tests" / "plugin_dist", root / "src")
    target = root / "site"
    pip = [sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation"]
    proc = subprocess.run(
        [*pip, "--no-index", "--quiet", "--target", str(target), str(source)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return target


def test_an_installed_entry_point_is_a_policy_name(
    site: Path, setup: SearchSetup, monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(PolicyError, match="unknown policy 'nearest_first'"):
        check_policy_name("nearest_first")
    monkeypatch.syspath_prepend(str(site))
    assert check_policy_name("nearest_first") == "nearest_first"
    (found,) = [p for p in available_policies() if p.name == "nearest_first"]
    assert (found.value, found.distribution, found.built_in) == (
        "etsearch_nearest:NearestFirst",
        "etsearch-nearest",
        False,
    )
    scenario = load_scenario("paper_fig22", [COARSE, "policy.name=nearest_first"])
    result = run_search(scenario, setup=setup)
    assert result.parameters["policy"] == "nearest_first"
    assert result.energy_used_J <= result.energy_budget_J and result.ended_at_best_explored
    # its own rule: every search move but the way home is to a node not measured before
    searched = [r for r in result.path if r.phase == "search"]
    assert len(searched) > 10 and all(r.measured for r in searched[:-1])


def test_etsearch_policies_lists_the_plugin(site: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(site)}
    proc = subprocess.run(
        [sys.executable, "-m", "etsearch", "policies", "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    listed = {p["name"]: p for p in json.loads(proc.stdout)}
    assert listed["paper"]["built_in"] is True
    assert listed["nearest_first"] == {
        "name": "nearest_first",
        "value": "etsearch_nearest:NearestFirst",
        "distribution": "etsearch-nearest",
        "built_in": False,
    }


def test_module_attribute_runs_the_example_policy(
    setup: SearchSetup, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(str(REPO / "examples"))
    scenario = load_scenario("paper_fig22", [COARSE, "policy.name=cheapest_policy:CheapestFirst"])
    result = run_search(scenario, setup=setup)
    again = run_search(scenario, setup=setup)
    assert result.to_dict() == again.to_dict()
    assert result.energy_used_J <= result.energy_budget_J and result.ended_at_best_explored
    searched = [r for r in result.path if r.phase == "search"]
    # always an unexplored node, but for the last move, home
    assert len(searched) > 5 and all(r.measured for r in searched[:-1])


def test_the_loop_refuses_a_plugin_move_that_breaks_the_rules(setup: SearchSetup) -> None:
    scenario = load_scenario("paper_fig22", [COARSE, f"policy.name={__name__}:BudgetBreaker"])
    with pytest.raises(PolicyError, match=r"chose node \d+ .*outside the explorable set"):
        run_search(scenario, setup=setup)


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("no_such_module_here:Policy", "cannot import 'no_such_module_here'"),
        (f"{__name__}:Nope", "has no attribute 'Nope'"),
        ("numpy:ndarray", "does not derive from etsearch.search.policy.BasePolicy"),
        ("math:pi", "neither a class nor callable"),
        ("json:dumps", "cannot build it with the keyword arguments positions, rows"),
    ],
)
def test_a_bad_reference_is_one_clear_error(name: str, message: str, setup: SearchSetup) -> None:
    scenario = load_scenario("paper_fig22", [COARSE, f"policy.name={name}"])
    with pytest.raises(PolicyError, match=message):
        run_search(scenario, setup=setup)


def test_a_bad_name_lists_the_choices() -> None:
    with pytest.raises(ScenarioError, match=r"policy.name = 'nope': unknown policy 'nope'; "):
        load_scenario("paper_fig22", ["policy.name=nope"])
    with pytest.raises(ScenarioError, match="not a module:attribute reference"):
        load_scenario("paper_fig22", ["policy.name='a b:c'"])
