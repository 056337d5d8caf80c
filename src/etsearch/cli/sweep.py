"""``etsearch sweep``: a grid of overrides × seeds, run in parallel and resumable."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from etsearch.choices import Executor
from etsearch.cli import _common as ui
from etsearch.cli._common import app, choice_option, stage_progress, write_json_atomic
from etsearch.files import atomic_write_text, check_output_dir


@app.command()
def sweep(
    file: Annotated[
        str, typer.Argument(help="Sweep YAML file, or a bundled name (etsearch scenarios).")
    ],
    workers: Annotated[
        int | None, typer.Option("--workers", help="Parallel runs (worker processes or Ray CPUs).")
    ] = None,
    executor: Annotated[
        Executor, choice_option(Executor, "--executor", help="local (processes here) or ray.")
    ] = Executor.LOCAL,
    address: Annotated[
        str | None,
        typer.Option("--address", help="Ray cluster address (HEAD:6379 or auto); default: local."),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Keep the runs in OUT/runs.jsonl; run the rest.")
    ] = False,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (default runs/sweeps/NAME).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the JSON to stdout.")] = False,
) -> None:
    """Run a grid of overrides × seeds in parallel; print and write the table.

    Each finished run is appended to OUT/runs.jsonl at once; --resume skips those runs.
    """
    from etsearch.experiments.sweep import load_sweep, run_sweep, sweep_table, sweep_table_markdown

    if address is not None and executor != "ray":
        raise typer.BadParameter("only used with --executor ray", param_hint="--address")
    folder = out or Path("runs") / "sweeps" / load_sweep(file)[0].name
    check_output_dir(folder, "--out")
    ui.STATE["resume_hint"] = (
        f"the finished runs are in {folder / 'runs.jsonl'}; "
        "rerun with --resume to run only the rest"
    )
    with stage_progress() as progress:
        result = run_sweep(
            file,
            workers=workers,
            progress=progress,
            out_dir=folder,
            resume=resume,
            executor=executor,
            address=address,
        ).to_dict()
    ui.STATE["resume_hint"] = None
    write_json_atomic(folder / "sweep.json", result)
    atomic_write_text(folder / "sweep.md", sweep_table_markdown(result))
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    head, cells = sweep_table(result)
    table = Table(title=f"sweep {result['name']}: {len(result['seeds'])} seeds per row")
    for col in head:
        table.add_column(col, justify="right")
    for row in cells:
        table.add_row(*row)
    (ui.err_console if as_json else ui.console).print(table)
    ui.err_console.print(
        f"wrote {folder / 'sweep.json'}, {folder / 'sweep.md'} and {folder / 'runs.jsonl'}"
    )
