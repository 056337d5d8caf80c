"""Scenario loading: the bundled files validate, and every kind of bad input is a clear error."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path
from typing import Any

import pytest
import yaml
from pydantic import ValidationError

from etsearch import Scenario, ScenarioError, load_scenario, scenario_path, scenarios_dir
from etsearch.config.scenario import apply_overrides

# benchmark suites live beside the scenarios they name
SUITES = {"policy_suite.yaml", "policy_suite_wide.yaml", "policy_suite_tight.yaml"}
SCENARIOS = sorted(p for p in scenarios_dir().glob("*.yaml") if p.name not in SUITES)


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_every_bundled_scenario_validates_and_grids(path: Path) -> None:
    scenario = load_scenario(path)
    nodes = scenario.nodes()
    assert nodes.nodes_realistic > 0


def test_every_bundled_yaml_is_a_scenario_or_a_suite() -> None:
    from etsearch.experiments.policy_benchmark import load_suite

    for name in SUITES:
        load_suite(scenarios_dir() / name)
    assert {p.name for p in scenarios_dir().glob("*.yaml")} == {p.name for p in SCENARIOS} | SUITES


def test_paper_scenario_is_the_papers_setup() -> None:
    s = load_scenario(scenario_path("paper"))
    assert s.space.L_M == 2.83
    assert s.space.chain == "paper"
    assert s.policy.k_est == 5.0 and s.policy.k_sd == 50.0
    assert s.robot.resolution == (1920, 1080)
    assert s.backend == "mujoco"  # the default scenario runs the whole loop
    assert load_scenario(scenario_path("paper_fig22")).backend == "analytic"


def test_scenarios_are_frozen() -> None:
    s = load_scenario(scenario_path("paper"))
    with pytest.raises(ValidationError):
        s.seed = 3  # type: ignore[misc]
    with pytest.raises(ValidationError):
        s.space.L_M = 2.9  # type: ignore[misc]


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def _paper_with(tmp_path: Path, **sections: dict) -> Path:
    data = yaml.safe_load(scenario_path("paper").read_text())
    for section, values in sections.items():
        if isinstance(values, dict):
            data.setdefault(section, {}).update(values)
        else:
            data[section] = values
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


BAD = [
    (
        {"energy": {"e_bound": -1.0}},
        r"energy\.e_bound = -1\.0: Input should be greater than or equal to 0",
    ),
    (
        {"space": {"grid_resolution": 0.0}},
        r"space\.grid_resolution = 0\.0: Input should be greater than 0",
    ),
    ({"space": {"grid_resolution": -0.02}}, r"space\.grid_resolution = -0\.02"),
    (
        {"space": {"L_M": 3.2}},
        r"space\.L_M = 3\.2 m is outside eq\. \(73\): need 2\.8292 <= L_M < 2\.9254",
    ),
    ({"space": {"L_M": 2.5}}, r"space\.L_M = 2\.5 m is outside eq\. \(73\)"),
    ({"space": {"L_VT": 3.0}}, r"space\.L_VT = 3\.0 m lets the arms interfere"),
    ({"space": {"L_M": float("nan")}}, r"space\.L_M = nan: Input should be a finite number"),
    (
        {"energy": {"e_threshold": float("inf")}},
        r"energy\.e_threshold = inf: Input should be a finite number",
    ),
    ({"policy": {"k_est": "five"}}, r"policy\.k_est = 'five': Input should be a valid number"),
    ({"policy": {"k_est": 0}}, r"policy\.k_est = 0: Input should be greater than 0"),
    (
        {"policy": {"evaluation": "mean"}},
        r"policy\.evaluation = 'mean': Input should be 'expected', 'expected_direct' or 'sampled'",
    ),
    ({"space": {"chain": "mine"}}, r"space\.chain = 'mine': Input should be 'paper' or 'table_a1'"),
    ({"energy": {"regeneration": 1}}, r"energy\.regeneration = 1: Input should be a valid boolean"),
    ({"seed": -1}, r"seed = -1: Input should be greater than or equal to 0"),
    ({"seed": 1.5}, r"seed = 1\.5: Input should be a valid integer"),
    (
        {"robot": {"resolution": [1000, 500]}},
        r"robot\.resolution = \[1000, 500\]: must be one of the Zed 2 modes",
    ),
    (
        {"energy": {"budget": 5}},
        r"unknown key 'energy\.budget'; allowed keys in energy: e_bound, e_threshold",
    ),
    (
        {"lighting": {"x": 1}},
        r"unknown key 'lighting'; allowed keys in the top level: name, description, seed",
    ),
    (
        {
            "noise": {
                "field": {
                    "kind": "gaussians",
                    "terms": [{"center": [1, 0, 1], "amplitude": 1, "width": -1}],
                }
            }
        },
        r"noise\.field\.terms\.0\.width = -1: Input should be greater than 0",
    ),
]


@pytest.mark.parametrize(("change", "pattern"), BAD)
def test_bad_values_name_the_field_the_value_and_the_rule(
    tmp_path: Path, change: dict, pattern: str
) -> None:
    path = _paper_with(tmp_path, **change)
    with pytest.raises(ScenarioError, match=pattern) as info:
        load_scenario(path)
    message = str(info.value)
    assert message.startswith(str(path))
    assert "\n" not in message


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.yaml")


def test_directory_is_not_a_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="not a file"):
        load_scenario(tmp_path)


def test_unreadable_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = _write(tmp_path, "name: x\n")

    real_open = os.open

    def deny(name: object, *args: Any, **kwargs: Any) -> int:
        if str(name) == str(path):
            raise PermissionError(13, "Permission denied", str(name))
        return real_open(name, *args, **kwargs)  # type: ignore[arg-type]

    # Tests run as root in CI, where chmod 0 does not stop reading; fail the open directly.
    monkeypatch.setattr(os, "open", deny)
    with pytest.raises(ScenarioError, match=r"cannot be opened \(Permission denied\)"):
        load_scenario(path)


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(ScenarioError, match=r"not a text file \(not UTF-8"):
        load_scenario(path)


def test_malformed_yaml_names_the_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "name: x\nspace: {L_M: 2.83\n")
    with pytest.raises(ScenarioError, match=r"malformed YAML at line \d+, column \d+"):
        load_scenario(path)


def test_duplicate_keys_are_errors(tmp_path: Path) -> None:
    path = _write(tmp_path, "name: x\nseed: 1\nseed: 2\n")
    with pytest.raises(ScenarioError, match="duplicate key 'seed'"):
        load_scenario(path)


def test_empty_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="empty"):
        load_scenario(_write(tmp_path, ""))


def test_top_level_must_be_a_mapping(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="mapping of sections, got list"):
        load_scenario(_write(tmp_path, "- 1\n- 2\n"))


def test_name_is_required(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="name: required field is missing"):
        load_scenario(_write(tmp_path, "seed: 1\n"))


def test_minimal_scenario_takes_the_defaults(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, "name: minimal\n"))
    assert s == Scenario(name="minimal")
    assert s.space.grid_resolution == pytest.approx(0.018)


def test_integers_are_accepted_for_floats(tmp_path: Path) -> None:
    s = load_scenario(_paper_with(tmp_path, energy={"e_bound": 20}))
    assert s.energy.e_bound == 20.0
    assert isinstance(s.energy.e_bound, float)


def test_overrides(tmp_path: Path) -> None:
    s = load_scenario(
        scenario_path("paper"), ["policy.k_est=10", "seed=7", "robot.resolution=[1280, 720]"]
    )
    assert s.policy.k_est == 10.0
    assert s.seed == 7
    assert s.robot.resolution == (1280, 720)
    with pytest.raises(ScenarioError, match=r"policy\.k_est = -1"):
        load_scenario(scenario_path("paper"), ["policy.k_est=-1"])
    with pytest.raises(ScenarioError, match=r"unknown key 'policy\.kest'"):
        load_scenario(scenario_path("paper"), ["policy.kest=1"])
    with pytest.raises(ScenarioError, match=r"expected section\.field=value"):
        apply_overrides({}, ["policy.k_est"])
    with pytest.raises(ScenarioError, match="is a value, not a section"):
        apply_overrides({"seed": 1}, ["seed.x=1"])
