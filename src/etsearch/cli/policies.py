"""``etsearch policies``: the policies ``policy.name`` can give, built in and installed."""

from __future__ import annotations

import json

import typer
from rich.table import Table

from etsearch.cli import _common as ui
from etsearch.cli._common import JsonOption, app


@app.command()
def policies(as_json: JsonOption = False) -> None:
    """List the search policies: the built-in ones and the installed plugins.

    A plugin is an entry point of the group ``etsearch.policies`` of an installed distribution;
    any ``module:attribute`` naming a BasePolicy subclass works too without being listed
    (``--set policy.name=my_package.policies:MyPolicy``; docs/extending.md).

    Example: etsearch policies --json
    """
    from etsearch.plugins import available_policies

    found = available_policies()
    if as_json:
        typer.echo(json.dumps([p.to_dict() for p in found], indent=2))
        return
    table = Table("name", "kind", "from", title="policies", title_justify="left")
    for p in found:
        kind = "built in" if p.built_in else "entry point"
        source = "etsearch" if p.built_in else f"{p.value} ({p.distribution})"
        table.add_row(p.name, kind, source)
    ui.console.print(table)
