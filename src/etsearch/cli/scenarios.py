"""``etsearch scenarios``: the scenario, sweep and suite files that ship with etsearch."""

from __future__ import annotations

import json

import typer
from rich.table import Table

from etsearch.cli import _common as ui
from etsearch.cli._common import JsonOption, app
from etsearch.config.bundled import bundled_files


@app.command()
def scenarios(as_json: JsonOption = False) -> None:
    """List the bundled scenarios, sweeps and suites; any command takes their names.

    A bundled file is found by name from any folder after ``pip install`` (``etsearch run
    paper``, ``etsearch sweep fig22_e_threshold``); a path to an existing file wins over a name.

    Example: etsearch scenarios --json
    """
    files = bundled_files()
    if as_json:
        typer.echo(json.dumps([f.to_dict() for f in files], indent=2))
        return
    table = Table("name", "kind", "description", title="bundled files", title_justify="left")
    for f in files:
        table.add_row(f.name, f.kind.value, f.description)
    ui.console.print(table)
