"""The ``etsearch`` command line.

Every deliberate error (:class:`~etsearch.errors.EtsearchError`) is printed as one line on
standard error and exits with code 2; usage errors also exit with 2.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from etsearch._version import __version__
from etsearch.errors import EtsearchError, UnreachableError
from etsearch.scenario import Scenario, load_scenario

__all__ = ["app", "main", "space_report"]

app = typer.Typer(
    name="etsearch",
    help="Energy-aware camera location search: a MuJoCo/Pinocchio testbed.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)

_out = Console()
_err = Console(stderr=True)

#: Settings of the root callback that every command reads: ``quiet`` (``--quiet/-q``).
_STATE: dict[str, Any] = {"quiet": False}

#: Keys of ``etsearch space --json`` that other tools read; keep the names.
SPACE_KEYS: tuple[str, ...] = (
    "r_V",
    "r_T",
    "r_Vr",
    "r_Tr",
    "theta1_deg",
    "theta2_deg",
    "L_VT_min",
    "L_M_min",
    "L_M_max",
    "d",
    "Z_max",
    "Z_min_op",
    "Z_max_op",
    "nodes_ideal",
    "nodes_realistic",
)


#: ``--set section.field=value``, repeatable, on every command that reads a scenario.
_SetOption = Annotated[
    list[str] | None, typer.Option("--set", help="Override a field: section.field=value.")
]
#: ``--json``: print a JSON object instead of a table.
_JsonOption = Annotated[bool, typer.Option("--json", help="Print a JSON object.")]


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"etsearch {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version_callback, is_eager=True, help="Print the version."
        ),
    ] = False,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="Draw no progress bars or spinners.")
    ] = False,
) -> None:
    """Energy-aware camera location search: a MuJoCo/Pinocchio testbed."""
    _STATE["quiet"] = quiet


def space_report(scenario: Scenario) -> dict[str, Any]:
    """The operational space of a scenario as a JSON-ready dict.

    The keys of :data:`SPACE_KEYS` come first; the rest of section 5's quantities, the Table A1
    radii (``table_a1``) and the grid settings follow.
    """
    geometry = scenario.geometry()
    nodes = scenario.nodes()
    full = geometry.to_dict()
    report: dict[str, Any] = {key: full[key] for key in SPACE_KEYS if key in full}
    report["nodes_ideal"] = nodes.nodes_ideal
    report["nodes_realistic"] = nodes.nodes_realistic
    report["grid_resolution"] = nodes.resolution
    report["scenario"] = scenario.name
    for key, value in full.items():
        report.setdefault(key, value)
    return report


def _space_table(report: dict[str, Any]) -> Table:
    table = Table(title=f"Camera operational space ({report['scenario']}, chain {report['chain']})")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("Table A1 value", justify="right")
    units = {"theta1_deg": "°", "theta2_deg": "°", "nodes_ideal": "", "nodes_realistic": ""}
    for key in SPACE_KEYS:
        value = report[key]
        text = (
            f"{value:.4f} {units.get(key, 'm')}".strip() if isinstance(value, float) else str(value)
        )
        beside = report["table_a1"].get(key)
        table.add_row(key, text, f"{beside:.4f} m" if beside is not None else "")
    table.add_row("grid_resolution", f"{report['grid_resolution']} m", "")
    return table


#: Labels of the bars of :func:`_stage_progress`, by stage name; other stages show their name.
_STAGE_LABELS: dict[str, str] = {"energy": "energy matrix rows", "runs": "runs"}


def _progress_enabled() -> bool:
    """Whether to draw progress: not ``--quiet``, and both stdout and stderr are terminals."""
    return not _STATE["quiet"] and _out.is_terminal and _err.is_terminal


def _no_progress(stage: str, done: int, total: int) -> None:
    """The callback of a quiet :func:`_stage_progress`: draws nothing."""


@contextmanager
def _stage_progress() -> Iterator[Callable[[str, int, int], None]]:
    """A progress callback ``update(stage, done, total)`` drawing one bar per stage on stderr.

    Each bar shows the count, the elapsed time and the estimated time left. Nothing is drawn
    under ``--quiet`` or when stdout or stderr is not a terminal (see :func:`_progress_enabled`);
    the callback is then a no-op. Stage names are free: ``"energy"`` and ``"runs"`` get the
    labels of :data:`_STAGE_LABELS`, any other stage is labelled with its name.

    Yields:
        ``update(stage, done, total)``: ``done`` of ``total`` items of ``stage`` are finished.
    """
    if not _progress_enabled():
        yield _no_progress
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=_err, transient=True) as bar:
        tasks: dict[str, Any] = {}

        def progress(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(_STAGE_LABELS.get(stage, stage), total=total)
            bar.update(tasks[stage], completed=done, total=total)

        yield progress


@contextmanager
def _status(message: str) -> Iterator[None]:
    """A spinner with ``message`` on stderr while the block runs; nothing when quiet."""
    if not _progress_enabled():
        yield
        return
    with _err.status(message):
        yield


def _load(path: str, overrides: list[str] | None = None, seed: int | None = None) -> Scenario:
    items = list(overrides or [])
    if seed is not None:
        items.append(f"seed={seed}")
    return load_scenario(path, items)


def _write_json_atomic(path: Path, obj: Any) -> None:
    """Write JSON so that an interrupted run never leaves a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(obj, fh, indent=2)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@app.command()
def validate(
    file: Annotated[str, typer.Argument(help="Scenario YAML file.")],
    set_: _SetOption = None,
) -> None:
    """Check a scenario file; exit 0 when it is valid, 2 with a one-line reason otherwise."""
    scenario = _load(file, set_)
    geometry = scenario.geometry()
    _out.print(
        f"{file}: ok (scenario {scenario.name!r}, seed {scenario.seed}, "
        f"L_M {geometry.L_M} m in [{geometry.L_M_min:.4f}, {geometry.L_M_max:.4f}) m)"
    )


@app.command()
def space(
    file: Annotated[str, typer.Argument(help="Scenario YAML file.")],
    as_json: _JsonOption = False,
    set_: _SetOption = None,
) -> None:
    """Compute the camera operational space of section 5 and its node counts."""
    report = space_report(_load(file, set_))
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    else:
        _out.print(_space_table(report))


@app.command()
def run(
    file: Annotated[str, typer.Argument(help="Scenario YAML file.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("runs/latest"),
    seed: Annotated[
        int | None, typer.Option("--seed", help="Override the scenario's seed.")
    ] = None,
    set_: _SetOption = None,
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
        str, typer.Option("--backend", help="analytic (model energy) or mujoco (simulated moves).")
    ] = "analytic",
    record: Annotated[
        Path | None,
        typer.Option("--record", help="Write a Rerun recording of the run (FILE.rrd)."),
    ] = None,
) -> None:
    """Run one search and write OUT/result.json (and OUT/path.png, or every figure with --plots)."""
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from etsearch.rows import default_cache_dir
    from etsearch.search import analytic_world, run_search, setup_search

    scenario = _load(file, set_, seed)
    recorder = None
    if record is not None:
        from etsearch.recording import RerunRecorder

        recorder = RerunRecorder(record)  # checks the path before any work
    with _status("building the node grid and the energy model"):
        setup = setup_search(scenario, cache_dir=default_cache_dir())
    from etsearch.backends import make_world

    _choice("--backend", backend, ("analytic", "mujoco"))
    with _stage_progress() as update:
        run_world = make_world(
            scenario,
            setup,
            backend,
            cache_dir=default_cache_dir(),
            progress=lambda done, total: update("rendering the true N map", done, total),
        )
    columns = (SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn())
    with Progress(*columns, console=_err, transient=True, disable=not _progress_enabled()) as bar:
        task = bar.add_task("searching", total=None)

        def progress(iterations: int, energy_left: float) -> None:
            bar.update(
                task,
                description=f"searching: {iterations} iterations, "
                f"{energy_left:.4g} J of {scenario.energy.e_bound:.4g} J left",
            )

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
    report = result.to_dict()
    report["backend"] = backend
    report["noise_source"] = scenario.noise.source
    if run_world.truth is not None:
        report["truth"] = run_world.truth.summary()
    measurements = getattr(world, "measurements", None)
    if measurements:
        report["frames"] = measurements
    report["scenario_file"] = str(Path(file).resolve())
    report["scenario_config"] = scenario.model_dump(mode="json")
    moves = getattr(world, "moves", None)
    if moves:
        ratios = np.array([m["energy_ratio"] for m in moves])
        report["energy_ratio"] = {
            "moves": int(ratios.size),
            "min": float(ratios.min()),
            "median": float(np.median(ratios)),
            "max": float(ratios.max()),
        }
    _write_json_atomic(out / "result.json", report)
    figures: list[Path] = []
    if plots:
        from etsearch.plotting import plot_result

        with _status("drawing the figures"):
            figures = plot_result(report, out, scenario=scenario, true_n=run_world.true_n)
    elif plot:
        from etsearch.plotting import plot_search

        true_n = run_world.true_n
        if true_n is None:
            true_n = analytic_world(scenario, setup).true_n
        figures = [plot_search(report, setup.positions, true_n, out / "path.png")]
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    summary = Table(title=f"search: {scenario.name} (seed {scenario.seed})")
    summary.add_column("quantity")
    summary.add_column("value", justify="right")
    rows = [
        ("iterations", f"{result.iterations} (+{result.initial_moves} to initial nodes)"),
        ("stop reason", result.stop_reason),
        ("final node", f"{result.final_node} at {np.round(result.final_position, 3).tolist()} m"),
        ("final N (measured / true)", f"{result.final_N:.3f} / {result.final_true_N:.3f}"),
        ("global minimum N", f"{result.global_min_N:.3f} (node {result.global_min_node})"),
        ("reached global minimum", str(result.reached_global_min)),
        ("energy used", f"{result.energy_used_J:.4g} of {result.energy_budget_J:.4g} J"),
        ("Avg_Dis_new (eq. 87)", f"{result.avg_dis_new_m:.4f} m"),
    ]
    if "energy_ratio" in report:
        r = report["energy_ratio"]
        rows.append(
            (
                "measured / model energy",
                f"{r['median']:.4f} (min {r['min']:.4f}, max {r['max']:.4f})",
            )
        )
    for key, value in rows:
        summary.add_row(key, value)
    (_err if as_json else _out).print(summary)
    written = [out / "result.json", *figures, *([record] if record is not None else [])]
    _err.print(f"wrote {', '.join(str(p) for p in written)}")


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
    """
    from etsearch.plotting import plot_file

    with _status("drawing the figures"):
        written = plot_file(target, out, scenario_file=scenario, dpi=dpi)
    for path in written:
        typer.echo(str(path))


energy_app = typer.Typer(
    help="Motor energy of camera moves (section 4.4).", invoke_without_command=True
)
bench_app = typer.Typer(help="Benchmarks that print figures as JSON.", no_args_is_help=True)
app.add_typer(energy_app, name="energy")
app.add_typer(bench_app, name="bench")

_MODEL_HELP = "Motor model: physical (consistent, default) or paper (eqs. 27-28 as printed)."


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise typer.BadParameter(f"{value!r}; choose one of {', '.join(allowed)}", param_hint=name)
    return value


@energy_app.callback()
def energy(
    ctx: typer.Context,
    from_: Annotated[
        tuple[float, float, float] | None,
        typer.Option("--from", help="Start: optical centre X Y Z in [m], camera arm base frame."),
    ] = None,
    to: Annotated[
        tuple[float, float, float] | None,
        typer.Option("--to", help="End: optical centre X Y Z in [m]."),
    ] = None,
    tau_delay: Annotated[
        float | None, typer.Option("--tau-delay", help="Delay constant τ_delay in [s].")
    ] = None,
    model: Annotated[str | None, typer.Option("--model", help=_MODEL_HELP)] = None,
    gravity: Annotated[
        str | None, typer.Option("--gravity", help="full (default) or balanced.")
    ] = None,
    scenario: Annotated[
        str | None, typer.Option("--scenario", help="Take the energy section from this file.")
    ] = None,
    set_: _SetOption = None,
    as_json: _JsonOption = False,
) -> None:
    """Cost one move from --from to --to (camera facing down), or run a subcommand."""
    if ctx.invoked_subcommand is not None:
        return
    if from_ is None or to is None:
        raise typer.BadParameter("give both --from X Y Z and --to X Y Z", param_hint="--from/--to")
    from etsearch.space import camera_configurations

    items = list(set_ or [])
    if tau_delay is not None:
        items.append(f"energy.tau_delay={tau_delay}")
    if model is not None:
        items.append(f"energy.motor_model={_choice('--model', model, ('physical', 'paper'))}")
    if gravity is not None:
        items.append(f"energy.gravity={_choice('--gravity', gravity, ('full', 'balanced'))}")
    base = scenario or str(_default_scenario())
    sc = _load(base, items)
    q = camera_configurations(np.array([from_, to], dtype=float))
    for point, row in zip((from_, to), q, strict=True):
        if not np.isfinite(row).all():
            raise UnreachableError(
                f"optical centre {list(point)} m: no IK solution inside the joint limits "
                "with the camera facing down"
            )
    move = sc.energy_model().move(q[0], q[1])
    report = {
        "from": list(from_),
        "to": list(to),
        "model": sc.energy.motor_model,
        "gravity": sc.energy.gravity,
        **move.to_dict(),
    }
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    table = Table(title="one move")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_row("energy", f"{move.energy_J:.6g} J")
    table.add_row("settling time", f"{move.settling_s:.3f} s")
    table.add_row("τ_delay used", f"{move.tau_delay_s:.3f} s")
    table.add_row("q_initial", " ".join(f"{v:.4f}" for v in move.q_initial) + " rad")
    table.add_row("q_final", " ".join(f"{v:.4f}" for v in move.q_final) + " rad")
    table.add_row("peak joint speeds", " ".join(f"{v:.3f}" for v in move.peak_speed) + " rad/s")
    table.add_row("exceeds a speed limit", str(move.exceeds_speed_limit))
    for key, value in move.breakdown_J.items():
        table.add_row(f"  {key}", f"{value:.6g} J")
    _out.print(table)


@energy_app.command("table1")
def energy_table1(
    model: Annotated[str, typer.Option("--model", help=_MODEL_HELP)] = "physical",
    gravity: Annotated[
        str, typer.Option("--gravity", help="balanced (default, as the paper) or full.")
    ] = "balanced",
    tau_in: Annotated[float, typer.Option("--tau-in", help="τ_in in [s].")] = 0.01,
    band: Annotated[float, typer.Option("--band", help="Settling band (fraction).")] = 0.03,
    regeneration: Annotated[bool, typer.Option("--regeneration", help="Count regen.")] = False,
    scenario: Annotated[
        str | None, typer.Option("--scenario", help="Take the motor parameters from this file.")
    ] = None,
    set_: _SetOption = None,
    as_json: _JsonOption = False,
) -> None:
    """Reproduce Table 1: energy and settling time of the paper's move against τ_delay."""
    from etsearch.experiments import table1

    motors = None
    if scenario is not None or set_:
        motors = _load(scenario or str(_default_scenario()), set_).energy.motors.parameters()
    result = table1(
        motor_model=_choice("--model", model, ("physical", "paper")),  # type: ignore[arg-type]
        gravity=_choice("--gravity", gravity, ("full", "balanced")),  # type: ignore[arg-type]
        tau_in=tau_in,
        band=band,
        regeneration=regeneration,
        motors=motors,
    )
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    table = Table(title=f"Table 1 ({model} motors, gravity {gravity}, τ_in = {tau_in} s)")
    for col in ("τ_delay [s]", "E [J]", "paper E [ws]", "t_s [s]", "paper t_s [s]"):
        table.add_column(col, justify="right")
    for r in result["rows"]:
        table.add_row(
            f"{r['tau_delay']:.1f}",
            f"{r['energy_J']:.4g}",
            f"{r['paper_energy_ws']:.3f}",
            f"{r['settling_s']:.3f}",
            f"{r['paper_settling_s']:.2f}",
        )
    _out.print(table)
    if "optimal_tau_delay" in result:
        _out.print(
            f"energy-optimal τ_delay = {result['optimal_tau_delay']:.3f} s "
            f"(E = {result['optimal_energy_J']:.4g} J)"
        )


@bench_app.command("energy")
def bench_energy_cmd(
    file: Annotated[str | None, typer.Argument(help="Scenario (default: paper.yaml).")] = None,
    targets: Annotated[int, typer.Option("--targets", help="Moves in the row.")] = 2000,
    repeats: Annotated[int, typer.Option("--repeats", help="Timing repeats.")] = 5,
    set_: _SetOption = None,
    as_json: _JsonOption = False,
) -> None:
    """Time one energy row of 2 000 targets against batched inverse dynamics alone."""
    from etsearch.bench import bench_energy

    with _status("benchmarking the energy row"):
        scenario = _load(file or str(_default_scenario()), set_)
        result = bench_energy(scenario, targets=targets, repeats=repeats)
    _print_figures(result, as_json)


@bench_app.command("sim")
def bench_sim_cmd(
    file: Annotated[
        str | None, typer.Argument(help="Scenario (default: paper_fig22.yaml).")
    ] = None,
    moves: Annotated[int, typer.Option("--moves", help="Simulated moves.")] = 20,
    set_: _SetOption = None,
    as_json: _JsonOption = False,
) -> None:
    """Wall time of one simulated move and the real-time factor of the MuJoCo cell."""
    from etsearch.assets import scenario_path
    from etsearch.bench import bench_sim

    with _status("benchmarking the simulated moves"):
        result = bench_sim(_load(file or str(scenario_path("paper_fig22")), set_), moves=moves)
    _print_figures(result, as_json)


@bench_app.command("record")
def bench_record_cmd(
    file: Annotated[
        str | None, typer.Argument(help="Scenario (default: paper_fig22.yaml).")
    ] = None,
    repeats: Annotated[int, typer.Option("--repeats", help="Timed runs of each kind.")] = 3,
    backend: Annotated[str, typer.Option("--backend", help="analytic or mujoco.")] = "analytic",
    cache: Annotated[
        bool,
        typer.Option(
            "--cache/--no-cache",
            help="Read a cached energy matrix as etsearch run does (--no-cache: rows computed "
            "during each run).",
        ),
    ] = True,
    set_: _SetOption = None,
    as_json: _JsonOption = False,
) -> None:
    """Time the same run with and without --record in one process; print the ratio."""
    from etsearch.assets import scenario_path
    from etsearch.recording import bench_record
    from etsearch.rows import default_cache_dir

    _choice("--backend", backend, ("analytic", "mujoco"))
    with _status("benchmarking the recording"):
        result = bench_record(
            _load(file or str(scenario_path("paper_fig22")), set_),
            repeats=repeats,
            backend=backend,
            cache_dir=default_cache_dir() if cache else None,
        )
    _print_figures(result, as_json)


@bench_app.command("policies")
def bench_policies_cmd(
    suite: Annotated[str, typer.Argument(help="Suite YAML file (scenarios/policy_suite.yaml).")],
    seeds: Annotated[int | None, typer.Option("--seeds", help="Seeds per cell.")] = None,
    workers: Annotated[int | None, typer.Option("--workers", help="Worker processes.")] = None,
    executor: Annotated[str, typer.Option("--executor", help="local or ray.")] = "local",
    address: Annotated[str | None, typer.Option("--address", help="Ray cluster address.")] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Output folder.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the JSON to stdout.")] = False,
) -> None:
    """Run every policy on every scenario of a suite; mean and 95 % interval per metric."""
    from etsearch.benchmark import bench_policies, policies_table_markdown

    _choice("--executor", executor, ("local", "ray"))
    with _stage_progress() as progress:
        result = bench_policies(
            suite,
            seeds=seeds,
            workers=workers,
            executor=executor,
            address=address,
            progress=progress,
        )
    folder = out or Path("runs") / "bench" / result["suite"]
    _write_json_atomic(folder / "policies.json", result)
    table = policies_table_markdown(result)
    (folder / "policies.md").write_text(table, encoding="utf-8")
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    else:
        _out.print(table)
    _err.print(f"wrote {folder / 'policies.json'} and {folder / 'policies.md'}")


def _print_figures(result: dict[str, Any], as_json: bool) -> None:
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            _out.print(f"{key}: {value}")


@app.command()
def sweep(
    file: Annotated[str, typer.Argument(help="Sweep YAML file.")],
    workers: Annotated[
        int | None, typer.Option("--workers", help="Parallel runs (worker processes or Ray CPUs).")
    ] = None,
    executor: Annotated[
        str, typer.Option("--executor", help="local (processes here) or ray.")
    ] = "local",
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
    from etsearch.sweep import load_sweep, run_sweep, sweep_table, sweep_table_markdown

    _choice("--executor", executor, ("local", "ray"))
    if address is not None and executor != "ray":
        raise typer.BadParameter("only used with --executor ray", param_hint="--address")
    folder = out or Path("runs") / "sweeps" / load_sweep(file)[0].name
    with _stage_progress() as progress:
        result = run_sweep(
            file,
            workers=workers,
            progress=progress,
            out_dir=folder,
            resume=resume,
            executor=executor,  # type: ignore[arg-type]
            address=address,
        )
    _write_json_atomic(folder / "sweep.json", result)
    (folder / "sweep.md").write_text(sweep_table_markdown(result), encoding="utf-8")
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    head, cells = sweep_table(result)
    table = Table(title=f"sweep {result['name']}: {len(result['seeds'])} seeds per row")
    for col in head:
        table.add_column(col, justify="right")
    for row in cells:
        table.add_row(*row)
    (_err if as_json else _out).print(table)
    _err.print(f"wrote {folder / 'sweep.json'}, {folder / 'sweep.md'} and {folder / 'runs.jsonl'}")


@bench_app.command("search")
def bench_search_cmd(
    file: Annotated[
        str | None, typer.Argument(help="Scenario for run_s (default: paper_fig22.yaml).")
    ] = None,
    explored: Annotated[int, typer.Option("--explored", help="Explored nodes.")] = 50,
    decisions: Annotated[int, typer.Option("--decisions", help="Timed decisions.")] = 50,
    set_: _SetOption = None,
    as_json: _JsonOption = False,
) -> None:
    """Median time of one policy decision, and the wall time of one run."""
    from etsearch.assets import scenario_path
    from etsearch.bench import bench_search

    with _status("benchmarking the search"):
        result = bench_search(
            _load(file or str(scenario_path("paper_fig22")), set_),
            explored=explored,
            decisions=decisions,
        )
    _print_figures(result, as_json)


@app.command()
def denoise(
    image: Annotated[
        str | None,
        typer.Argument(
            metavar="IMAGE",
            help="Image file, read as grey by OpenCV (default: skimage.data.camera).",
        ),
    ] = None,
    snr_db: Annotated[
        float,
        typer.Option("--snr-db", help="SNR in dB, 10·log10(mean(x²)/σ²), from -20 to 60."),
    ] = 5.0,
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("runs/denoise"),
    seed: Annotated[int, typer.Option("--seed", help="Seed of the noise.")] = 0,
) -> None:
    """Section 2: filters against averaging N frames; write Figures 2-4 and OUT/denoise.json."""
    from etsearch.denoise import compare_denoising, load_image, write_figures

    pixels = load_image(image) if image is not None else None
    with _stage_progress() as update:
        result = compare_denoising(
            pixels,
            snr_db=snr_db,
            seed=seed,
            image_name=image,
            progress=lambda done, total: update("averaging frames", done, total),
        )
    _write_json_atomic(out / "denoise.json", result.to_dict())
    figures = write_figures(result, out)
    table = Table(title=f"denoising {result.image_name} at {snr_db:g} dB (σ = {result.sigma:.4f})")
    for col in ("method", "PSNR \\[dB]", "SSIM", "HF power ratio", "HF transfer"):
        table.add_column(col, justify="left" if col == "method" else "right")
    for m in result.methods.values():
        ratios = (f"{v:.3f}" for v in (m.ssim, m.hf_power_ratio, m.hf_transfer))
        table.add_row(m.label, f"{m.psnr_db:.2f}", *ratios)
    _out.print(table)
    _err.print(f"wrote {out / 'denoise.json'} and {', '.join(p.name for p in figures.values())}")


@app.command()
def truth(
    file: Annotated[str, typer.Argument(help="Scenario YAML file.")],
    out: Annotated[
        Path | None, typer.Option("--out", help="Also write OUT/truth.npz and OUT/truth.json.")
    ] = None,
    set_: _SetOption = None,
    as_json: _JsonOption = False,
) -> None:
    """Render every realistic node once and give the true N map (cached on disk)."""
    from rich.markup import escape

    from etsearch.rows import default_cache_dir
    from etsearch.search import scenario_field
    from etsearch.space import camera_configurations
    from etsearch.truth import compute_truth

    scenario = _load(file, set_)
    with _status("building the node grid"):
        positions = scenario.nodes().realistic_positions
        q = camera_configurations(positions, camera=scenario.camera())
    field = scenario_field(scenario) if scenario.noise.source == "field" else None
    with _stage_progress() as update:
        tm = compute_truth(
            scenario,
            positions,
            q,
            field=field,
            cache_dir=default_cache_dir(),
            progress=lambda done, total: update("rendering the nodes", done, total),
        )
    report = tm.summary(scenario.space.grid_resolution)
    report["scenario"] = scenario.name
    if out is not None:
        tm.save(out / "truth.npz")
        _write_json_atomic(out / "truth.json", report)
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    table = Table(title=f"true N map: {scenario.name} ({report['source']})")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    rows = [
        ("nodes", str(report["nodes"])),
        (
            "σ_true [DN] min / median / max",
            f"{report['sigma_min']:.3f} / {report['sigma_median']:.3f} / {report['sigma_max']:.3f}",
        ),
        (
            "N min / median / max",
            f"{report['N_min']:g} / {report['N_median']:g} / {report['N_max']:g}",
        ),
        ("global minimum", f"node {report['global_min_node']}"),
        ("local minima", str(len(report["local_minima"]))),
        ("gain [dB]", "{:.2f} to {:.2f}".format(*report["gain_db_range"])),
        ("interference σ [DN]", "{:.3f} to {:.3f}".format(*report["interference_range"])),
    ]
    for key, value in rows:
        table.add_row(escape(key), value)
    _out.print(table)


@app.command()
def average(
    file: Annotated[str, typer.Argument(help="Scenario YAML file.")],
    node: Annotated[int, typer.Option("--node", help="Realistic node index.")] = 0,
    frames: Annotated[
        str, typer.Option("--frames", help="Comma-separated frame counts N to average.")
    ] = "1,4,16,64",
    eye: Annotated[str, typer.Option("--eye", help="left or right.")] = "left",
    set_: _SetOption = None,
    as_json: _JsonOption = False,
) -> None:
    """Average N frames at a node and check the achieved σ against σ/√N."""
    from rich.markup import escape

    from etsearch.averaging import average_at_node

    scenario = _load(file, set_)
    try:
        ns = [int(v) for v in frames.split(",") if v.strip()]
    except ValueError:
        raise EtsearchError(
            f"--frames {frames!r}: give comma-separated whole numbers, e.g. 1,4,16,64"
        ) from None
    _choice("--eye", eye, ("left", "right"))
    with _stage_progress() as update:
        result = average_at_node(
            scenario,
            node,
            ns,
            eye=eye,
            progress=lambda done, total: update("averaging frames", done, total),
        )
    report = result.to_dict()
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    table = Table(
        title=f"averaging at node {result.node} ({result.eye} eye, {result.channel}): "
        f"σ_true {result.sigma_true:.3f}, σ̂ {result.sigma_estimate:.3f} DN, "
        f"N needed {result.N_needed}"
    )
    for col in ("N", "σ/√N [DN]", "two_frame [DN]", "ratio", f"{result.estimator} [DN]"):
        table.add_column(escape(col), justify="right")
    for pt in result.points:
        table.add_row(
            str(pt.n),
            f"{pt.sigma_expected:.4f}",
            f"{pt.sigma_two_frame:.4f}",
            f"{pt.ratio:.4f}",
            f"{pt.sigma_estimate:.4f}",
        )
    _out.print(table)


@app.command()
def estimate(
    image: Annotated[
        str, typer.Argument(help="Image file: grey, BGR or BGRA, 8 or 16 bit (cv2.imread).")
    ],
    estimator: Annotated[
        str,
        typer.Option(
            "--estimator",
            help="liu2013 (default), immerkaer, wavelet_mad, chen2015 or two_frame.",
        ),
    ] = "liu2013",
    second: Annotated[
        str | None, typer.Option("--second", help="Second frame of the same pose (two_frame).")
    ] = None,
    channel: Annotated[
        str, typer.Option("--channel", help="grey (BT.709, default), red, green or blue.")
    ] = "grey",
    as_json: _JsonOption = False,
) -> None:
    """Estimate the noise σ of one image, on the 0–255 scale (16-bit files too)."""
    from etsearch.errors import ImageError
    from etsearch.noise import ESTIMATOR_NAMES, estimate_sigma, read_image

    if estimator not in ESTIMATOR_NAMES:
        raise ImageError(
            f"--estimator {estimator!r} is unknown; choose one of {', '.join(ESTIMATOR_NAMES)}"
        )
    first = read_image(image)
    other = read_image(second) if second is not None else None
    if other is not None and other.bit_depth != first.bit_depth:
        raise ImageError(f"--second is {other.bit_depth} bit, IMAGE is {first.bit_depth} bit")
    result = estimate_sigma(
        first.pixels,
        estimator,
        second=None if other is None else other.pixels,
        channel=channel,
    )
    report = result.to_dict()
    report["sigma"] = result.sigma / first.scale
    report.update(
        sigma_native=result.sigma,
        scale="0-255" if first.bit_depth == 8 else "0-255 (sigma_native: 0-65535)",
        bit_depth=first.bit_depth,
        layout=first.layout,
        shape=list(first.pixels.shape),
        file=str(first.path),
    )
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    patches = f", {result.patches} patches" if result.patches is not None else ""
    native = f" ({result.sigma:.4g} on the 16-bit scale)" if first.bit_depth == 16 else ""
    _out.print(
        f"{first.path}: σ = {report['sigma']:.4f} on 0–255{native} "
        f"({estimator}, {channel} channel{patches})"
    )


@bench_app.command("noise")
def bench_noise_cmd(
    file: Annotated[
        str | None, typer.Argument(help="Scenario of the renders (default: paper.yaml).")
    ] = None,
    quick: Annotated[
        bool, typer.Option("--quick", help="One render, three skimage images, one seed.")
    ] = False,
    seeds: Annotated[
        int | None, typer.Option("--seeds", help="Noise draws per image and σ (default 10).")
    ] = None,
    set_: _SetOption = None,
    as_json: _JsonOption = False,
) -> None:
    """Accuracy (renders, skimage.data) and 1080p speed of every noise estimator; targets."""
    from etsearch.noise_bench import bench_noise, noise_table_markdown

    scenario = _load(file or str(_default_scenario()), set_)
    with _stage_progress() as progress:
        result = bench_noise(seeds=seeds, quick=quick, scenario=scenario, progress=progress)
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    else:
        _out.print(noise_table_markdown(result), markup=False)


def _default_scenario() -> Path:
    from etsearch.assets import scenario_path

    return scenario_path("paper")


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``etsearch`` console script.

    Usage errors are reported by the CLI library (exit code 2); etsearch's own errors are
    printed here as one line, also with exit code 2.
    """
    try:
        app(args=argv)
    except EtsearchError as exc:
        message = " ".join(str(exc).split())
        print(f"etsearch: error: {message}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
