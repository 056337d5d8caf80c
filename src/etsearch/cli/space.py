"""``etsearch validate`` and ``etsearch space``: check a scenario, report its operational space."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.table import Table

from etsearch.cli import _common as ui
from etsearch.cli._common import JsonOption, ScenarioArgument, SetOption, app, load

if TYPE_CHECKING:
    from etsearch.config.scenario import Scenario


def _space_report(scenario: Scenario) -> dict[str, Any]:
    """The operational space of a scenario as a JSON-ready dict.

    The keys of :data:`etsearch.robot.cell.SPACE_KEYS` come first; the rest of section 5's
    quantities, the Table A1 radii (``table_a1``) and the grid settings follow. For an arm other
    than the IRB 4600 the space is numerical: the cell's figures
    (:meth:`etsearch.robot.arm_cell.ArmCell.to_dict`: ``L_VT_disjoint`` = r_Vr + r_Tr from the
    model, ``d``, ``Z_max``) and the counts of every check
    (:meth:`etsearch.robot.numerical_space.NumericalNodeGrid.to_dict`), ``chain`` ``numerical``.
    The IRB 4600's report ends with ``configuration`` (``space.configuration``) and
    ``flipped_nodes``: realistic nodes whose chosen configuration has the wrist turned over
    although an unturned solution exists (0 under ``continuous``).

    ``nodes_ideal`` and ``nodes_realistic`` count positions (a position is realistic where one
    of its poses is); ``poses_realistic`` counts the nodes a search moves over (the realistic
    positions without poses) and ``poses_per_orientation`` each orientation's.
    """
    figures = scenario.cell().space_figures()
    nodes = scenario.nodes()
    report = dict(figures.headline)
    report["nodes_ideal"] = nodes.positions_ideal()
    report["nodes_realistic"] = nodes.positions_realistic()
    report["poses_realistic"] = nodes.nodes_realistic
    report["poses_per_orientation"] = nodes.poses_per_orientation()
    if nodes.has_poses:
        report["angle_weight_m_per_rad"] = nodes.angle_weight_m
    report["marker_margin_px"] = float(scenario.space.marker_margin_px)
    report["grid_resolution"] = nodes.resolution
    report["scenario"] = scenario.name
    for key, value in figures.details.items():
        report.setdefault(key, value)
    if scenario.closed_form:  # the IK branch rule and the nodes it leaves with a flipped wrist
        from etsearch.robot.space import flipped_nodes

        q = scenario.cell().configurations(nodes)
        flipped = flipped_nodes(
            nodes.realistic_positions,
            q,
            camera=scenario.camera(),
            rotations=nodes.realistic_rotations,
        )
        report["configuration"] = str(scenario.space.configuration)
        report["flipped_nodes"] = int(flipped.sum())
    return report


def _arm_space_table(report: dict[str, Any]) -> Table:
    table = Table(title=f"Camera operational space ({report['scenario']}, {report['robot']})")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for key in ("L_M", "L_VT", "L_VT_disjoint", "r_Vr", "r_Tr", "d", "Z_max"):
        table.add_row(key, f"{report[key]:.4f} m")
    for key in (
        "candidates",
        "reachable_looking_down",
        "dexterous",
        "self_collision",
        "tool_interference",
        "nodes_realistic",
    ):
        table.add_row(key, str(report[key]))
    table.add_row("grid_resolution", f"{report['grid_resolution']} m")
    return table


def _space_table(report: dict[str, Any]) -> Table:
    from etsearch.robot.cell import SPACE_KEYS

    if report["chain"] == "numerical":
        return _arm_space_table(report)
    table = Table(title=f"Camera operational space ({report['scenario']}, chain {report['chain']})")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("Table A1 value", justify="right")
    units = {"theta1_deg": "°", "theta2_deg": "°", "nodes_ideal": "", "nodes_realistic": ""}
    for key in SPACE_KEYS:
        value = report[key]
        text = (
            f"{value:.4f} {units.get(key, 'm')}".strip() if isinstance(value, float) else str(value)
        )
        beside = report["table_a1"].get(key)
        table.add_row(key, text, f"{beside:.4f} m" if beside is not None else "")
    table.add_row("grid_resolution", f"{report['grid_resolution']} m", "")
    if len(report["poses_per_orientation"]) > 1:
        table.add_row("poses_realistic", str(report["poses_realistic"]), "")
        for name, count in report["poses_per_orientation"].items():
            table.add_row(f"  {name}", str(count), "")
    if "flipped_nodes" in report:
        label = f"flipped_nodes ({report['configuration']})"
        table.add_row(label, str(report["flipped_nodes"]), "")
    return table


@app.command()
def validate(
    file: ScenarioArgument,
    set_: SetOption = None,
) -> None:
    """Check a scenario file; exit 0 when it is valid, 2 with a one-line reason otherwise.

    Everything etsearch run checks before its search is checked here (the node grid and the
    noise field on it included), so validate accepts exactly what run accepts.

    Example: etsearch validate scenarios/paper.yaml
    """
    from etsearch.search.loop import check_field

    scenario = load(file, set_)
    nodes = scenario.nodes()
    check_field(scenario, nodes.realistic_positions)
    scenario.policy.start.check_within(nodes.realistic_positions)
    summary = scenario.cell().summary(nodes)
    ui.console.print(f"{file}: ok (scenario {scenario.name!r}, seed {scenario.seed}, {summary})")


def _numerical_report(scenario: Scenario) -> dict[str, Any]:
    """The numerical operational space of the scenario's arm beside the closed form's.

    The view cone and the tool arm come from the scenario's geometry; ``agreement`` is the
    Jaccard agreement of the two realistic node sets (docs/arms.md). Only the IRB 4600 has a
    closed form to compare with.

    Raises:
        ScenarioError: The scenario's arm is not the IRB 4600 (its space is numerical already).
    """
    geometry = scenario.cell().geometry()
    if geometry is None:
        from etsearch.errors import ScenarioError

        raise ScenarioError(
            f"--numerical: robot.model {str(scenario.robot.model)!r} has no closed form to "
            "compare with; its space is numerical already (etsearch space without --numerical)",
            field="robot.model",
        )
    from etsearch.robot.numerical_space import (  # SciPy's spatial: imported on use
        ToolArmEnvelope,
        ViewCone,
        agreement,
        build_numerical_nodes,
    )

    closed = scenario.nodes()
    grid = build_numerical_nodes(
        str(scenario.robot.model),
        ViewCone.from_geometry(geometry),
        closed.resolution,
        tool_arm=ToolArmEnvelope.from_geometry(geometry),
    )
    report: dict[str, Any] = {"scenario": scenario.name, "chain": geometry.chain}
    report.update(grid.to_dict())
    report["closed_form_realistic"] = closed.nodes_realistic
    report["agreement"] = agreement(grid.lattice[grid.realistic], closed.lattice[closed.realistic])
    return report


@app.command()
def space(
    file: ScenarioArgument,
    as_json: JsonOption = False,
    set_: SetOption = None,
    numerical: Annotated[
        bool,
        typer.Option(
            "--numerical",
            help="Also build the numerical space (DLS IK, dexterity, collisions; slow on fine "
            "grids) and its agreement with the closed form.",
        ),
    ] = False,
) -> None:
    """Compute the camera operational space of section 5 and its node counts.

    Example: etsearch space scenarios/paper.yaml --set space.grid_resolution=0.03 --json
    """
    scenario = load(file, set_)
    report = _space_report(scenario)
    if numerical:
        report["numerical"] = _numerical_report(scenario)
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    else:
        ui.console.print(_space_table(report))
        if numerical:
            ui.console.print(
                "numerical space: "
                + ", ".join(f"{k} {v}" for k, v in report["numerical"].items() if k != "scenario")
            )
