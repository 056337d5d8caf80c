"""``etsearch schema ...``: JSON Schemas of the files etsearch reads, for editors and tools."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from etsearch.cli import _common as ui
from etsearch.cli._common import MARKUP_MODE, app
from etsearch.files import atomic_write_text

schema_app = typer.Typer(
    help="JSON Schemas of the files etsearch reads (scenario YAML), for editors and tools.\n\n"
    "Example: etsearch schema scenario --out scenario.schema.json",
    no_args_is_help=True,
    rich_markup_mode=MARKUP_MODE,
)
app.add_typer(schema_app, name="schema")


@schema_app.command("scenario")
def schema_scenario(
    out: Annotated[
        Path | None, typer.Option("--out", help="Write the schema to this file, not stdout.")
    ] = None,
) -> None:
    """Print the JSON Schema of scenario files, generated from the pydantic models.

    Editors that read JSON Schema complete and check scenario YAML with it; see
    docs/scenarios.md ("Editor support").

    Example: etsearch schema scenario --out scenario.schema.json
    """
    from etsearch.config.schema import scenario_json_schema

    text = json.dumps(scenario_json_schema(), indent=2, ensure_ascii=False) + "\n"
    if out is None:
        typer.echo(text, nl=False)
        return
    atomic_write_text(out, text)
    ui.err_console.print(f"wrote {out}", markup=False)
