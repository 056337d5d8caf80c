"""``etsearch run`` and ``etsearch plot``: one search, its result.json and its figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from etsearch.choices import Backend
from etsearch.cli import _common as ui
from etsearch.cli._common import (
    ScenarioArgument,
    SetOption,
    app,
    choice_option,
    load,
    search_progress,
    stage_progress,
    status,
    write_json_atomic,
)
from etsearch.cli.reports import quantity_table, run_report, run_summary_rows
from etsearch.files import check_output_dir
from etsearch.stages import stage


@app.command()
def run(
    file: ScenarioArgument,
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("runs/latest"),
    seed: Annotated[
        int | None, typer.Option("--seed", help="Override the scenario's seed.")
    ] = None,
    set_: SetOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Also print the JSON to stdout.")] = False,
    plot: Annotated[bool, typer.Option("--plot/--no-plot", help="Write OUT/path.png.")] = True,
    plots: Annotated[
        bool,
        typer.Option(
            "--plots",
            help="Write every figure of etsearch plot to OUT: path, history, space, joint "
            "responses (implies --plot).",
        ),
    ] = False,
    backend: Annotated[
        Backend | None,
        choice_option(
            Backend,
            "--backend",
            help="analytic (model energy) or mujoco (simulated moves, rendered frames); "
            "default: the scenario's backend.",
        ),
    ] = None,
    record: Annotated[
        Path | None,
        typer.Option("--record", help="Write a Rerun recording of the run (FILE.rrd)."),
    ] = None,
) -> None:
    """Run one search and write OUT/result.json (and OUT/path.png, or every figure with --plots).

    Example: etsearch run scenarios/paper_fig22.yaml --out runs/a --seed 3 --set policy.k_est=10
    """
    from etsearch.dynamics.energy_rows import default_cache_dir
    from etsearch.search.loop import analytic_world, run_search, setup_search

    scenario = load(file, set_, seed)
    check_output_dir(out, "--out")  # before any work: a run is never lost to its output folder
    recorder = None
    if record is not None:
        from etsearch.viz.recording import RerunRecorder

        recorder = RerunRecorder(record)  # checks the path before any work
    with status("building the node grid and the energy model"), stage("setup"):
        setup = setup_search(scenario, cache_dir=default_cache_dir())
    from etsearch.sim.backends import make_world

    with stage_progress() as update, stage("setup"):
        run_world = make_world(
            scenario,
            setup,
            backend or scenario.backend,
            cache_dir=default_cache_dir(),
            progress=lambda done, total: update("rendering the true N map", done, total),
        )
    with search_progress(scenario.energy.e_bound) as progress:
        world = run_world.world
        try:
            result = run_search(
                scenario,
                setup=setup,
                progress=progress,
                world=world,
                observer=recorder,
                true_n=run_world.true_n,
            )
        finally:
            run_world.close()
    report = run_report(result, scenario, file, run_world)
    write_json_atomic(out / "result.json", report)
    figures: list[Path] = []
    if plots:
        from etsearch.viz.figures import plot_result

        with status("drawing the figures"), stage("plots"):
            figures = plot_result(report, out, scenario=scenario, true_n=run_world.true_n)
    elif plot:
        from etsearch.viz.figures import plot_search

        true_n = run_world.true_n
        if true_n is None:
            true_n = analytic_world(scenario, setup).true_n
        with stage("plots"):
            figures = [plot_search(report, setup.positions, true_n, out / "path.png")]
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    title = f"search: {scenario.name} (seed {scenario.seed})"
    truth_n = run_world.true_n
    if truth_n is None and scenario.noise.source == "field":
        truth_n = analytic_world(scenario, setup).true_n  # the field at the nodes: cheap
    summary = quantity_table(title, run_summary_rows(result, report, truth_n))
    (ui.err_console if as_json else ui.console).print(summary)
    written = [out / "result.json", *figures, *([record] if record is not None else [])]
    ui.err_console.print(f"wrote {', '.join(str(p) for p in written)}")


@app.command()
def plot(
    target: Annotated[
        Path,
        typer.Argument(
            help="A run's result.json (or its folder), or a sweep's sweep.json, runs.jsonl or "
            "output folder."
        ),
    ],
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (default: TARGET's folder).")
    ] = None,
    scenario: Annotated[
        str | None,
        typer.Option("--scenario", help="Scenario file for a result.json without scenario_config."),
    ] = None,
    dpi: Annotated[int, typer.Option("--dpi", min=20, max=600, help="PNG resolution.")] = 100,
) -> None:
    """Draw the figures of a run (path, history, space, joint responses) or of a sweep.

    For a result.json the scenario is rebuilt from its scenario_config key (or --scenario).
    For a sweep: line plots of each metric against one varied field, heat maps for two.

    Example: etsearch plot runs/latest/result.json --out runs/latest --dpi 150
    """
    from etsearch.viz.figures import plot_file

    with status("drawing the figures"):
        written = plot_file(target, out, scenario_file=scenario, dpi=dpi)
    for path in written:
        typer.echo(str(path))
