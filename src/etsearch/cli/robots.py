"""``etsearch robots``: the camera arms ``robot.model`` can name, with reach, payload and DoF."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import typer
from rich.table import Table

from etsearch.cli import _common as ui
from etsearch.cli._common import JsonOption, app

if TYPE_CHECKING:
    from etsearch.robot.arms import RobotInfo


def _robots_table(rows: list[RobotInfo]) -> Table:
    table = Table(title="Camera arms (robot.model)")
    for column in (
        "robot.model",
        "arm",
        "DoF",
        "payload",
        "reach",
        "model reach",
        "mass",
        "drive train",
    ):
        table.add_column(column, justify="left" if column in ("robot.model", "arm") else "right")
    for row in rows:
        table.add_row(
            row.name,
            row.title,
            str(row.dof),
            f"{row.payload_kg:g} kg",
            f"{row.reach_m:.3f} m",
            f"{row.reach_model_m:.3f} m",
            f"{row.mass_kg:.1f} kg",
            row.motor_preset or "none yet",
        )
    return table


@app.command()
def robots(as_json: JsonOption = False) -> None:
    """List the camera arms: DoF, rated payload, reach (datasheet and model) and moving mass.

    Example: etsearch robots --json
    """
    from etsearch.robot.arms import ROBOT_MODELS, robot_info  # imported on use: --help is fast

    rows = [robot_info(name) for name in ROBOT_MODELS]
    if as_json:
        typer.echo(json.dumps({"robots": [row.to_dict() for row in rows]}, indent=2))
    else:
        ui.console.print(_robots_table(rows))
        ui.console.print(
            "payload and reach: makers' datasheets; model reach: largest horizontal distance of "
            "the flange from axis 1 over 4 096 seeded configurations; mass: moving links + camera"
        )
