"""The camera cell interface: the closed form for the IRB 4600, the numerical cell otherwise."""

from __future__ import annotations

import numpy as np
import pytest

from etsearch.config.scenario import load_scenario
from etsearch.errors import ScenarioError
from etsearch.robot.cell import SPACE_KEYS, CameraCell, ClosedFormCell, NumericalCell
from etsearch.robot.kinematics import IRB4600
from etsearch.robot.space import build_nodes, camera_configurations, compute_geometry


def test_the_irb4600_has_the_closed_form_cell() -> None:
    scenario = load_scenario("paper", ["space.grid_resolution=0.05"])
    cell: CameraCell = scenario.cell()
    assert isinstance(cell, ClosedFormCell)
    assert cell.robot == "irb4600"
    geometry = compute_geometry(scenario.space_parameters())
    assert cell.geometry() == geometry
    assert cell.layout() == geometry
    nodes = cell.nodes()
    expected = build_nodes(geometry, 0.05, camera=scenario.camera())
    np.testing.assert_array_equal(nodes.positions, expected.positions)
    np.testing.assert_array_equal(nodes.realistic, expected.realistic)
    q = cell.configurations(nodes)
    np.testing.assert_array_equal(q, camera_configurations(nodes.realistic_positions))
    np.testing.assert_array_equal(scenario.configurations(nodes), q)
    assert cell.joint_limits() == IRB4600()
    figures = cell.space_figures()
    assert list(figures.headline) == [k for k in SPACE_KEYS if k in figures.headline]
    assert figures.details["chain"] == "paper"
    assert cell.summary(nodes).startswith(f"{nodes.nodes_realistic} nodes, L_M 2.83 m in [")


def test_closed_form_errors_name_the_space_field() -> None:
    scenario = load_scenario("paper")
    cell = ClosedFormCell(scenario.space_parameters().with_overrides(L_M=0.5))
    with pytest.raises(ScenarioError) as info:
        cell.check()
    assert str(info.value).startswith("space.")
    assert info.value.field is not None and info.value.field.startswith("space")


def test_other_arms_have_the_numerical_cell() -> None:
    scenario = load_scenario("ur5_cell")
    cell = scenario.cell()
    assert isinstance(cell, NumericalCell)
    assert cell.robot == "ur5"
    assert cell.geometry() is None
    with pytest.raises(ScenarioError, match="closed-form geometry"):
        scenario.geometry()
    limits = cell.joint_limits()
    assert len(limits.max_speed) == 6
