"""``etsearch compare``: two or more runs' results side by side."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from etsearch.cli import _common as ui
from etsearch.cli._common import app


@app.command()
def compare(
    runs: Annotated[
        list[Path],
        # described in the docstring: Typer would show the argument's type as <list[Path]>
        typer.Argument(metavar="RUN", hidden=True),
    ],
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object.")] = False,
    plot: Annotated[
        bool,
        typer.Option("--plot", help="Also draw their paths and N against energy in one figure."),
    ] = False,
    out: Annotated[Path, typer.Option("--out", help="The figure's file, with --plot.")] = Path(
        "compare.png"
    ),
) -> None:
    """Outcome, final N, regret, energy, moves, and when each run first measured its final node.

    RUN: two or more runs, each a result.json file or the folder holding it (runs/latest too).

    --json prints {"runs": [...]}, one object per run with the same figures.

    Example: etsearch compare runs/paper-s0-20261225-101500 runs/latest --plot
    """
    from rich.table import Table

    from etsearch.search.compare import compare_runs

    comparison = compare_runs(runs)
    if plot:
        from etsearch.files import check_output_file
        from etsearch.viz.compare_figure import plot_comparison

        check_output_file(out, "--out")
        written = plot_comparison(comparison, out)
    if as_json:
        typer.echo(json.dumps(comparison.to_dict(), indent=2))
    else:
        table = Table(title="runs compared")
        table.add_column("quantity")
        for k in range(len(comparison.runs)):
            table.add_column(f"run {k + 1}", justify="right")
        for key, values in comparison.rows():
            table.add_row(key, *values)
        for k, figures in enumerate(comparison.runs):
            ui.console.print(f"run {k + 1}: {figures.run}")
        ui.console.print(table)
    if plot:
        ui.err_console.print(f"wrote {written}")
