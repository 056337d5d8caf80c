"""``etsearch compare``: two or more runs' results side by side."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from etsearch.cli import _common as ui
from etsearch.cli._common import (
    JsonOption,
    ScenarioArgument,
    SetOption,
    app,
    load,
    stage_progress,
)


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


@app.command("compare-orientations")
def compare_orientations(
    file: ScenarioArgument,
    seeds: Annotated[
        int, typer.Option("--seeds", min=1, help="Seeds 0 … N−1, each run in both modes.")
    ] = 5,
    set_: SetOption = None,
    as_json: JsonOption = False,
    workers: Annotated[
        int, typer.Option("--workers", min=1, help="Runs in parallel (processes).")
    ] = 1,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot",
            metavar="PNG",
            help="Also draw the final poses over the grid and each seed's precision.",
        ),
    ] = None,
) -> None:
    """The same seeds with the camera fixed looking down and with its orientation searched.

    Mode fixed is the paper's grid (space.orientations [down], no frame margin); mode searched
    is the scenario as written. Each row: mode, seed, unobservable_visited (visited nodes where
    the marker was not observable), precision_m and marker_error_m of the final observation,
    energy_used_J and final_N. --json prints {"scenario", "orientations", "rows", "summary"};
    --plot draws the final poses over the grid and each seed's precision.

    Example: etsearch compare-orientations paper_pose --seeds 5 --json
    """
    from rich.markup import escape
    from rich.table import Table

    from etsearch.experiments.orientation_comparison import ROW_KEYS
    from etsearch.experiments.orientation_comparison import (
        compare_orientations as run_comparison,
    )

    scenario = load(file, set_)
    if plot is not None:
        from etsearch.files import check_output_file

        check_output_file(plot, "--plot")
    with stage_progress() as update:
        comparison = run_comparison(
            scenario,
            file,
            range(seeds),
            list(set_ or []),
            workers=workers,
            progress=lambda done, total: update("runs", done, total),
        )
    if plot is not None:
        from etsearch.viz.pose_figure import plot_orientations

        written = plot_orientations(comparison, scenario.nodes(), scenario.marker_position(), plot)
        ui.err_console.print(f"wrote {written}")
    if as_json:
        typer.echo(json.dumps(comparison.to_dict(), indent=2))
        return
    table = Table(title=f"orientation fixed (down) against searched: {comparison.scenario}")
    keys = (*ROW_KEYS, "final_orientation")
    for key in keys:
        text = key in ("mode", "final_orientation")
        label = _LABELS.get(key, key.replace("_", " "))
        table.add_column(
            escape(label),
            justify="left" if text else "right",
            no_wrap=text,
            min_width=len("searched") if text else None,
        )
    for row in comparison.rows:
        d = row.to_dict()
        table.add_row(*(_cell(d[key]) for key in keys))
    ui.console.print(table)
    summary = comparison.summary()
    line = (
        f"final node unobservable: fixed {summary.final_unobservable['fixed']}, searched "
        f"{summary.final_unobservable['searched']} of {summary.seeds} seeds"
    )
    if summary.precision_compared:
        line += (
            f"; searched at least as precise as fixed in "
            f"{summary.searched_at_least_as_precise} of {summary.precision_compared}"
        )
    ui.console.print(line)


_LABELS = {
    "unobservable_visited": "visits unseen",
    "precision_m": "precision [m]",
    "marker_error_m": "error [m]",
    "energy_used_J": "energy [J]",
    "final_orientation": "orientation",
}


def _cell(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
