"""``etsearch run`` and ``etsearch plot``: one search, its result.json and its figures."""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from etsearch.choices import Backend, NoiseSource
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
from etsearch.cli.run_dirs import new_run_dir, point_latest
from etsearch.errors import ArgumentError, RecordingError, SearchInterrupted
from etsearch.files import check_output_dir
from etsearch.stages import stage

if TYPE_CHECKING:
    from etsearch.config.scenario import Scenario
    from etsearch.search.checkpoint import Checkpoint
    from etsearch.search.loop import SearchObserver, SearchSetup
    from etsearch.search.report import RunReport
    from etsearch.search.result import SearchResult
    from etsearch.sim.backends import RunWorld
    from etsearch.viz.recording import RerunRecorder


#: :data:`etsearch.search.checkpoint.CHECKPOINT_FILE`, here so that ``--help`` imports nothing.
_CHECKPOINT_FILE = "checkpoint.pkl"


@app.command()
def run(
    file: ScenarioArgument,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Output folder (default: a new runs/<scenario>-s<seed>-<time>/, and "
            "runs/latest links to it once the run is written).",
        ),
    ] = None,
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
    resume: Annotated[
        Path | None,
        typer.Option(
            "--resume",
            help="Go on with the interrupted run in this folder, from its checkpoint.pkl (give "
            "the scenario, --set and --seed it ran with).",
        ),
    ] = None,
) -> None:
    """Run one search and write OUT/result.json (and OUT/path.png, or every figure with --plots).

    Without --out each run gets a folder of its own under runs/ (runs/<scenario>-s<seed>-<UTC
    time>/), and runs/latest links to the newest; etsearch compare reads them side by side.
    The run writes OUT/checkpoint.pkl as it goes; Ctrl-C or SIGTERM writes OUT/result.json with
    the path so far (stop_reason: interrupted), and --resume OUT goes on to the result an
    uninterrupted run gives.

    Example: etsearch run scenarios/paper_fig22.yaml --out runs/a --seed 3 --set policy.k_est=10
    """
    scenario = load(file, set_, seed)
    world_kind = str(backend or scenario.backend)
    checkpoint = _checkpoint(scenario, world_kind, out, resume, record)
    # before any work: a run is never lost to its output folder
    own = out is None and resume is None
    out = resume or out or new_run_dir(scenario.name, scenario.seed)
    check_output_dir(out, "--out")
    try:
        recorder = _recorder(record)  # checks the path before any work
        ui.STATE["resume_hint"] = lambda: _resume_hint(file, out, set_, seed, recorder)
        setup, run_world, result = _checkpointed_search(
            scenario, file, backend, out, recorder, checkpoint
        )
    except SearchInterrupted:
        if own:
            point_latest(out)
        raise
    except BaseException:
        if own and not any(out.iterdir()):
            out.rmdir()  # a run that wrote nothing leaves no empty folder behind
        raise
    ui.STATE["resume_hint"] = None
    report = run_report(result, scenario, file, run_world)
    write_json_atomic(out / "result.json", report.to_dict())
    (out / _CHECKPOINT_FILE).unlink(missing_ok=True)  # the result is written: not needed
    if recorder is not None and recorder.error is not None:  # the result is saved; say so
        raise RecordingError(f"{recorder.error}; the run's result is in {out / 'result.json'}")
    figures = _figures(report, scenario, setup, run_world, out, plot=plot or plots, all_=plots)
    if own and (warning := point_latest(out)):
        ui.err_console.print(f"etsearch: warning: {warning}")
    if as_json:
        typer.echo(json.dumps(report.to_dict(), indent=2))
    _print_summary(report, scenario, setup, run_world, to_err=as_json)
    written = [out / "result.json", *figures, *([record] if record is not None else [])]
    ui.err_console.print(f"wrote {', '.join(str(p) for p in written)}")


def _recorder(record: Path | None) -> RerunRecorder | None:
    """The Rerun recorder of ``--record`` (its path checked now), or None."""
    if record is None:
        return None
    from etsearch.viz.recording import RerunRecorder

    return RerunRecorder(record)


def _checkpointed_search(
    scenario: Scenario,
    file: str,
    backend: Backend | None,
    out: Path,
    recorder: RerunRecorder | None,
    checkpoint: Checkpoint | None,
) -> tuple[SearchSetup, RunWorld, SearchResult]:
    """Set up and run the search with its checkpoint in ``out`` (replaying ``checkpoint``).

    On Ctrl-C or SIGTERM the path so far is written to ``out/result.json`` before the
    :class:`~etsearch.errors.SearchInterrupted` goes on (within the CLI's second).
    """
    from etsearch.search.checkpoint import CheckpointWorld

    setup, run_world = _setup(scenario, backend)
    scenario.policy.start.check_within(setup.positions)
    run_world.world = CheckpointWorld(
        run_world.world,
        out / _CHECKPOINT_FILE,
        scenario=scenario.model_dump(mode="json"),
        backend=str(run_world.backend),
        resume=checkpoint,
    )
    try:
        return setup, run_world, _search(scenario, setup, run_world, recorder)
    except SearchInterrupted as exc:
        report = run_report(exc.result, scenario, file, run_world)
        write_json_atomic(out / "result.json", report.to_dict())
        raise


def _checkpoint(
    scenario: Scenario, world: str, out: Path | None, resume: Path | None, record: Path | None
) -> Checkpoint | None:
    """The checkpoint to resume from (``--resume``), checked against this run, or None."""
    if resume is None:
        return None
    from etsearch.search.checkpoint import CHECKPOINT_FILE, read_checkpoint

    if out is not None and out.resolve() != resume.resolve():
        raise ArgumentError("--out and --resume name different folders; --resume is the output")
    if record is not None:
        raise ArgumentError("--record cannot be combined with --resume (record a new run)")
    found = read_checkpoint(resume / CHECKPOINT_FILE)
    found.check(scenario.model_dump(mode="json"), world)
    return found


def _resume_hint(
    file: str, out: Path, set_: list[str] | None, seed: int | None, recorder: RerunRecorder | None
) -> str | None:
    """What to tell the user after Ctrl-C: where the path so far is and how to go on.

    Nothing is said of the path before the start node was measured (no result.json yet); the
    recording so far (``--record``'s partial file) is named where it was written.
    """
    said = []
    if (out / "result.json").is_file():
        args = ["etsearch", "run", file, *[a for item in set_ or [] for a in ("--set", item)]]
        args += ["--seed", str(seed)] if seed is not None else []
        said.append(
            f"the path so far is in {out / 'result.json'}; to go on: "
            + shlex.join([*args, "--resume", str(out)])
        )
    if recorder is not None and recorder.partial_path.is_file():
        said.append(f"the recording so far is in {recorder.partial_path}")
    return "; ".join(said) or None


def _setup(scenario: Scenario, backend: Backend | None) -> tuple[SearchSetup, RunWorld]:
    """The node grid and energy model of a run, and the world it runs in."""
    from etsearch.dynamics.energy_rows import checked_cache_dir
    from etsearch.search.loop import setup_search
    from etsearch.sim.backends import make_world

    with status("building the node grid and the energy model"), stage("setup"):
        setup = setup_search(scenario, cache_dir=checked_cache_dir())
    with stage_progress() as update, stage("setup"):
        run_world = make_world(
            scenario,
            setup,
            backend or scenario.backend,
            cache_dir=checked_cache_dir(),
            progress=lambda done, total: update("rendering the true N map", done, total),
        )
    return setup, run_world


def _search(
    scenario: Scenario, setup: SearchSetup, run_world: RunWorld, recorder: SearchObserver | None
) -> SearchResult:
    """The search itself, with its progress bar; the world is closed afterwards."""
    from etsearch.search.loop import run_search

    with search_progress(scenario.energy.e_bound) as progress:
        try:
            return run_search(
                scenario,
                setup=setup,
                progress=progress,
                world=run_world.world,
                observer=recorder,
                true_n=run_world.true_n,
            )
        finally:
            run_world.close()


def _figures(
    report: RunReport,
    scenario: Scenario,
    setup: SearchSetup,
    run_world: RunWorld,
    out: Path,
    *,
    plot: bool,
    all_: bool,
) -> list[Path]:
    """OUT/path.png (``plot``), or every figure of etsearch plot (``all_``); the written paths."""
    if all_:
        from etsearch.viz.figures import plot_result

        with status("drawing the figures"), stage("plots"):
            return plot_result(report, out, scenario=scenario, true_n=run_world.true_n)
    if not plot:
        return []
    from etsearch.search.loop import analytic_world
    from etsearch.viz.figures import plot_search

    true_n = run_world.true_n
    if true_n is None:
        true_n = analytic_world(scenario, setup).true_n
    with stage("plots"):
        return [plot_search(report, setup.positions, true_n, out / "path.png")]


def _print_summary(
    report: RunReport, scenario: Scenario, setup: SearchSetup, run_world: RunWorld, *, to_err: bool
) -> None:
    """The summary table of the run (to stderr when the JSON goes to stdout)."""
    from etsearch.search.loop import analytic_world

    title = f"search: {scenario.name} (seed {scenario.seed})"
    truth_n = run_world.true_n
    if truth_n is None and scenario.noise.source == NoiseSource.FIELD:
        truth_n = analytic_world(scenario, setup).true_n  # the field at the nodes: cheap
    summary = quantity_table(title, run_summary_rows(report, truth_n))
    (ui.err_console if to_err else ui.console).print(summary)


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
