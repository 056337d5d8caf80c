"""``etsearch sweep``: a grid of overrides × seeds, run in parallel and resumable."""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from etsearch.choices import Executor
from etsearch.cli import _common as ui
from etsearch.cli._common import (
    AddressOption,
    ExecutorOption,
    SetOption,
    app,
    stage_progress,
    write_json_atomic,
)
from etsearch.files import atomic_write_text, check_output_dir
from etsearch.folder_lock import lock_folder


@app.command()
def sweep(
    file: Annotated[
        str, typer.Argument(help="Sweep YAML file, or a bundled name (etsearch scenarios).")
    ],
    workers: Annotated[
        int | None, typer.Option("--workers", help="Parallel runs (worker processes or Ray CPUs).")
    ] = None,
    executor: ExecutorOption = Executor.LOCAL,
    address: AddressOption = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Keep the runs in OUT/runs.jsonl; run the rest.")
    ] = False,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (default runs/sweeps/NAME).")
    ] = None,
    set_: SetOption = None,
    seeds: Annotated[
        int | None,
        typer.Option(
            "--seeds", min=1, max=100_000, help="Seeds 0..N-1 per row instead of the file's."
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the JSON to stdout.")] = False,
) -> None:
    """Run a grid of overrides × seeds in parallel; print and write the table.

    Each finished run is appended to OUT/runs.jsonl at once; --resume skips those runs.
    --set adds to the file's set (and wins over it); it cannot fix a field the file varies.

    Example: etsearch sweep scenarios/sweeps/table2_k_est.yaml --seeds 5 --set policy.k_sd=30
    """
    from etsearch.experiments.sweep import load_sweep, run_sweep, sweep_table, sweep_table_markdown
    from etsearch.experiments.sweep_log import RUNS_FILE, check_runs_file

    if address is not None and executor != Executor.RAY:
        raise typer.BadParameter("only used with --executor ray", param_hint="--address")
    folder = out or Path("runs") / "sweeps" / load_sweep(file)[0].name
    check_output_dir(folder, "--out")
    check_runs_file(folder / RUNS_FILE)
    with lock_folder(folder, "--out"):  # a second sweep on this folder: one line, exit 2
        # told on Ctrl-C (etsearch.cli.app): how many runs are kept and the command to resume
        ui.STATE["resume_hint"] = lambda: _resume_hint(file, folder, set_, seeds)
        with stage_progress() as progress:
            result = run_sweep(
                file,
                workers=workers,
                progress=progress,
                out_dir=folder,
                resume=resume,
                executor=executor,
                address=address,
                overrides=set_ or (),
                seeds=seeds,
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


def _resume_hint(file: str, folder: Path, set_: list[str] | None, seeds: int | None) -> str:
    """What to tell the user after Ctrl-C: how many runs are kept and the command to resume."""
    from etsearch.experiments.sweep import RUNS_FILE, read_runs

    kept = len(read_runs(folder / RUNS_FILE))
    args = ["etsearch", "sweep", file, "--out", str(folder)]
    args += [a for item in set_ or [] for a in ("--set", item)]
    args += ["--seeds", str(seeds)] if seeds is not None else []
    return (
        f"{kept} finished runs are kept in {folder / RUNS_FILE}; "
        f"to run only the rest: {shlex.join([*args, '--resume'])}"
    )
