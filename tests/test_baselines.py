"""Baseline policies: the same rules as the paper's, and each behaves as documented."""

from __future__ import annotations

import numpy as np
import pytest

from etsearch import ArgumentError, ScenarioError, load_scenario, scenario_path
from etsearch.config.scenario import parse_scenario
from etsearch.experiments.policy_benchmark import load_suite
from etsearch.search.baselines import POLICY_NAMES, energy_tour, make_policy
from etsearch.search.loop import run_search, setup_search
from helpers import replay_reserve_ok


@pytest.fixture(scope="module")
def setup():
    base = _scenario("paper", 0)
    s = setup_search(base)
    s.rows.precompute()
    return s


def _scenario(policy: str, seed: int, **energy: float):
    return parse_scenario(
        {
            "name": "baselines",
            "seed": seed,
            "space": {"grid_resolution": 0.05},
            "energy": {"e_bound": 8e6, "e_threshold": 2e6, "samples": 32, **energy},
            "noise": {
                "estimator_noise": 0.05,
                "field": {
                    "kind": "two_minimum",
                    "global_center": [1.4, 0.1, 1.65],
                    "local_center": [1.55, -0.1, 1.45],
                },
            },
            "policy": {"name": policy},
        }
    )


@pytest.mark.parametrize("policy", POLICY_NAMES)
def test_every_policy_keeps_the_rules(policy: str, setup) -> None:
    for seed in range(3):
        scenario = _scenario(policy, seed)
        result = run_search(scenario, setup=setup).to_dict()
        assert result["parameters"]["policy"] == policy
        assert result["energy_used_J"] <= scenario.energy.e_bound * (1 + 1e-12)
        assert result["final_node"] == result["path"][-1]["index"]
        assert replay_reserve_ok(result, setup, scenario.energy.e_threshold)
        again = run_search(scenario, setup=setup).to_dict()
        assert again == result


def test_greedy_is_the_paper_without_exploration(setup) -> None:
    # With K_sd = 0 the IDW estimate never goes below the best measured N, so the greedy policy
    # stops as soon as it is at (or back at) its best node: pure exploitation.
    greedy = run_search(_scenario("greedy", 1), setup=setup)
    paper = run_search(_scenario("paper", 1), setup=setup)
    assert greedy.iterations <= paper.iterations
    assert greedy.final_node == greedy.best_explored_node


def test_random_depends_on_the_seed(setup) -> None:
    paths = {
        tuple(r.index for r in run_search(_scenario("random", s), setup=setup).path)
        for s in range(4)
    }
    assert len(paths) > 1


def test_brute_force_follows_one_tour_and_visits_more_nodes(setup) -> None:
    # 8 kJ: brute force's cheap tour covers 59 of the 96 nodes, the paper's policy 34
    rich = run_search(_scenario("brute_force", 0, e_bound=8e3, e_threshold=8e2), setup=setup)
    paper = run_search(_scenario("paper", 0, e_bound=8e3, e_threshold=8e2), setup=setup)
    assert rich.explored_nodes > paper.explored_nodes
    assert rich.final_node == rich.best_explored_node


def test_energy_tour_is_a_permutation_and_2opt_helps(rng) -> None:
    pts = rng.uniform(0, 1, (40, 2))
    cost = np.linalg.norm(pts[:, None] - pts[None], axis=-1) ** 2
    cost = cost * (1.0 + 0.1 * rng.uniform(size=cost.shape))  # asymmetric
    tour = energy_tour(cost, 3)
    assert tour[0] == 3 and sorted(tour.tolist()) == list(range(40))
    nn = energy_tour(cost, 3, max_passes=0)

    def length(o):
        return float(np.sum(cost[o[:-1], o[1:]]))

    assert length(tour) <= length(nn) + 1e-12


def test_gp_ei_uses_the_surrogate(setup) -> None:
    result = run_search(_scenario("gp_ei", 2), setup=setup)
    assert result.iterations > 0
    assert result.final_node == result.best_explored_node


def test_unknown_policy_is_a_scenario_error() -> None:
    with pytest.raises(ScenarioError, match=r"policy\.name = 'annealing'"):
        load_scenario(scenario_path("paper_fig22"), ["policy.name=annealing"])


def test_the_suite_ships_and_validates() -> None:
    cfg, entries = load_suite(scenario_path("policy_suite"))
    assert set(cfg.policies) == set(POLICY_NAMES) - {"paper_adaptive"}
    names = [e[0] for e in entries]
    for base in ("two_minimum", "narrow_far_well", "equal_minima", "smooth_bowl"):
        assert base in names and f"{base}_noisy" in names


def test_the_tight_suite_ships_with_budgets_that_bind() -> None:
    """Every scenario of the tight suite: the paper's 2 185-node grid and a budget of at most
    800 J, about what the cheapest multi-hop path to the farthest node costs (the oracle's
    binding was measured on the full matrix, docs/policies.md)."""
    cfg, entries = load_suite(scenario_path("policy_suite_tight"))
    assert set(cfg.policies) == set(POLICY_NAMES) and cfg.seeds == 20  # paper_adaptive too
    names = [e[0] for e in entries]
    assert len(names) == 10 and all(f"{n}_noisy" in names for n in names[::2])
    for _, file, overrides in entries:
        assert load_scenario(file).space.grid_resolution == 0.018
        assert "space.grid_resolution" not in overrides
        assert 500.0 <= overrides["energy.e_bound"] <= 800.0


def test_bench_policies_cli_on_a_tiny_suite(tmp_path) -> None:
    import json
    import subprocess
    import sys

    import yaml

    from etsearch import scenarios_dir

    coarse = {"space.grid_resolution": 0.05, "energy.samples": 32, "energy.e_bound": 8.0e6}
    suite = {
        "seeds": 2,
        "policies": ["paper", "random"],
        "noisy_variant": {"noise.estimator_noise": 0.15},
        "scenarios": [
            {"name": "tiny", "scenario": str(scenarios_dir() / "paper_fig22.yaml"), "set": coarse}
        ],
    }
    path = tmp_path / "suite.yaml"
    path.write_text(yaml.safe_dump(suite))
    env = {**__import__("os").environ, "ETSEARCH_CACHE": str(tmp_path / "cache")}
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "etsearch",
            "bench",
            "policies",
            str(path),
            "--workers",
            "1",
            "--out",
            str(tmp_path / "o"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        env=env,
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["scenarios"] == ["tiny", "tiny_noisy"]
    assert len(result["rows"]) == 4
    for row in result["rows"]:
        assert row["runs"] == 2
        assert row["budget_violations"]["mean"] == 0.0
        for metric in (
            "final_regret",
            "best_regret",
            "reached_global_min",
            "energy_used_J",
            "stranded_runs",
            "iterations",
            "images_total",
        ):
            assert row[metric]["low"] <= row[metric]["mean"] <= row[metric]["high"]
        assert len(row["final_regret_by_seed"]) == 2
        assert np.mean(row["final_regret_by_seed"]) == pytest.approx(row["final_regret"]["mean"])
    assert (tmp_path / "o" / "policies.md").read_text().count("\n") == 6
    summary = {s["policy"]: s for s in result["summary"]}
    paper, other = summary["paper"], summary["random"]
    assert paper["paired_vs_paper"]["mean_difference"] == 0.0
    assert paper["paired_vs_paper"]["wilcoxon_p"] == 1.0
    paired = other["paired_vs_paper"]
    assert paired["pairs"] == 4 and set(paired) >= {"mean_difference", "ci95", "wilcoxon_p"}
    mine = [v for r in result["rows"] if r["policy"] == "random" for v in r["final_regret_by_seed"]]
    ref = [v for r in result["rows"] if r["policy"] == "paper" for v in r["final_regret_by_seed"]]
    assert paired["mean_difference"] == pytest.approx(np.mean(np.subtract(mine, ref)))
    for s in summary.values():
        used, to_best, after = (
            s["mean_energy_used_J"],
            s["mean_energy_to_best_J"],
            s["mean_energy_after_best_J"],
        )
        assert 0.0 <= to_best <= used and 0.0 <= after <= used


def test_an_unknown_policy_names_the_choices() -> None:
    with pytest.raises(ArgumentError, match="unknown policy 'nope'; choose one of paper"):
        make_policy(
            "nope",
            positions=np.zeros((1, 3)),
            rows=None,
            e_threshold=0.0,
            rng=np.random.default_rng(0),
        )
