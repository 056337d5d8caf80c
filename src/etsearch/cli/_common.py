"""What every command shares: the Typer apps, consoles, options, progress and file writing."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.table import Table

from etsearch._version import __version__
from etsearch.choices import Executor
from etsearch.errors import ArgumentError
from etsearch.files import atomic_write_json, save_elsewhere

if TYPE_CHECKING:
    from etsearch.config.scenario import Scenario

E = TypeVar("E", bound=StrEnum)

#: Help texts are plain text, not Rich markup: units such as ``[m]`` and ``[s]`` must show.
MARKUP_MODE = None

app = typer.Typer(
    name="etsearch",
    help="Energy-aware camera location search: a MuJoCo/Pinocchio testbed.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=MARKUP_MODE,
)


#: Its help is the docstring of its callback, ``etsearch.cli.energy.energy``.
energy_app = typer.Typer(
    invoke_without_command=True,
    rich_markup_mode=MARKUP_MODE,
)
bench_app = typer.Typer(
    help="Benchmarks that print figures as JSON.\n\nExample: etsearch bench search --json",
    no_args_is_help=True,
    rich_markup_mode=MARKUP_MODE,
)
app.add_typer(energy_app, name="energy")
app.add_typer(bench_app, name="bench")


def keep_headers(table: Table, console: Console) -> Table:
    """Fit ``table`` into ``console``'s width without cutting a word of a header.

    On a narrow terminal (80 columns) Rich shrinks every column evenly until the headers are
    cut (``robot.m…``). Here each column keeps at least its longest word (of its header and
    cells, or of its header alone where those do not fit), and the widest columns give way
    first: they get a common cap, the largest with which the table fits, and wrap their cells
    under it. A table that fits as it is is left alone; one whose header words alone are wider
    than the console keeps them whole and overflows. Returns the same table.
    """
    from rich.measure import Measurement

    def measure(renderable: Any) -> Measurement:
        return Measurement.get(console, console.options, renderable)

    columns = table.columns
    heads = [measure(column.header) for column in columns]
    cells = [[measure(cell) for cell in column.cells] for column in columns]
    natural = [
        max([h.maximum] + [c.maximum for c in cs]) for h, cs in zip(heads, cells, strict=True)
    ]
    words = [max([h.minimum] + [c.minimum for c in cs]) for h, cs in zip(heads, cells, strict=True)]
    _, right, _, left = table.padding
    borders = (len(columns) + 1 if table.show_edge else len(columns) - 1) if table.box else 0
    available = console.options.max_width - borders - (left + right) * len(columns)
    if sum(natural) <= available:
        return table
    floor = words if sum(words) <= available else [h.minimum for h in heads]
    cap = max(natural)
    while (
        cap > 1
        and sum(min(n, max(f, cap)) for n, f in zip(natural, floor, strict=True)) > available
    ):
        cap -= 1
    for column, n, f in zip(columns, natural, floor, strict=True):
        column.min_width = max(column.min_width or 0, f)
        if n > max(f, cap):
            column.max_width = max(f, cap)
    return table


class TableConsole(Console):
    """A console that prints every :class:`rich.table.Table` through :func:`keep_headers`."""

    def print(self, *objects: Any, **kwargs: Any) -> None:
        for obj in objects:
            if isinstance(obj, Table):
                keep_headers(obj, self)
        super().print(*objects, **kwargs)


console = TableConsole()


err_console = TableConsole(stderr=True)


#: Settings of the root callback that every command reads: ``quiet`` (``--quiet/-q``) and
#: ``progress`` (``--progress/--no-progress``: True or False forces it, None decides by terminal).
STATE: dict[str, Any] = {"quiet": False, "progress": None}


#: ``--set section.field=value``, repeatable, on every command that reads a scenario.
SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="<section.field=value>",
        help="Override a field; repeat the option for several (--set a.b=1 --set c.d=2).",
    ),
]


#: ``--json``: print a JSON object instead of a table.
JsonOption = Annotated[bool, typer.Option("--json", help="Print a JSON object.")]
#: A scenario argument: a path, or the name of a bundled scenario (``etsearch scenarios``).
ScenarioArgument = Annotated[
    str, typer.Argument(help="Scenario YAML file, or a bundled name (etsearch scenarios).")
]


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
    progress: Annotated[
        bool | None,
        typer.Option(
            "--progress/--no-progress",
            help="Draw progress on stderr, or not, whatever stderr is (default: only when "
            "stderr is a terminal).",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Energy-aware camera location search: a MuJoCo/Pinocchio testbed.

    Example: etsearch --no-progress run scenarios/paper_fig22.yaml --json
    """
    if quiet and progress:
        raise typer.BadParameter("--quiet and --progress contradict each other", param_hint="-q")
    STATE["quiet"] = quiet
    STATE["progress"] = progress


#: Labels of the bars of :func:`stage_progress`, by stage name; other stages show their name.
STAGE_LABELS: dict[str, str] = {"energy": "energy matrix rows", "runs": "runs"}


def progress_enabled() -> bool:
    """Whether to draw progress on stderr.

    ``--progress`` and ``--no-progress`` decide when given; otherwise progress is drawn unless
    ``--quiet``, whenever stderr is a terminal, whatever stdout is (so
    ``etsearch truth ... --json > t.json`` still shows its bar).
    """
    if STATE["progress"] is not None:
        return bool(STATE["progress"])
    return not STATE["quiet"] and err_console.is_terminal


def progress_console() -> Console:
    """The console progress is drawn on: stderr, as a terminal even when forced onto a file."""
    if err_console.is_terminal or not progress_enabled():
        return err_console
    return Console(stderr=True, force_terminal=True, width=err_console.width)


def no_progress(stage: str, done: int, total: int) -> None:
    """The callback of a quiet :func:`stage_progress`: draws nothing."""


@contextmanager
def stage_progress() -> Iterator[Callable[[str, int, int], None]]:
    """A progress callback ``update(stage, done, total)`` drawing one bar per stage on stderr.

    Each bar shows the count, the elapsed time and the estimated time left. Nothing is drawn
    under ``--quiet`` or ``--no-progress``, or when stderr is not a terminal and ``--progress``
    is not given (see :func:`progress_enabled`); the callback is then a no-op. Stage names are
    free: ``"energy"`` and ``"runs"`` get the labels of :data:`STAGE_LABELS`, any other stage is
    labelled with its name.

    Yields:
        ``update(stage, done, total)``: ``done`` of ``total`` items of ``stage`` are finished.
    """
    if not progress_enabled():
        yield no_progress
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
    with Progress(*columns, console=progress_console(), transient=True) as bar:
        tasks: dict[str, Any] = {}

        def progress(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(STAGE_LABELS.get(stage, stage), total=total)
            bar.update(tasks[stage], completed=done, total=total)

        yield progress


@contextmanager
def status(message: str) -> Iterator[None]:
    """A spinner with ``message`` on stderr while the block runs; nothing when quiet."""
    if not progress_enabled():
        yield
        return
    with progress_console().status(message):
        yield


def search_label(initial: int, moves: int, energy_left: float, e_bound: float) -> str:
    """The text of the search's progress bar: the moves so far and the energy left in [J]."""
    return f"search: {initial} initial + {moves} moves, {energy_left:.4g} of {e_bound:.4g} J left"


def budget_eta_s(elapsed_s: float, spent_J: float, e_bound_J: float) -> float | None:
    """Seconds until the budget is spent at the run's average rate so far, or None.

    ``elapsed_s × (e_bound_J − spent_J) / spent_J``: the whole run's rate, not that of the last
    30 s as Rich's default estimate has it, which swings when moves and measurements take very
    different times (a MuJoCo run's rendered measurements). None before any energy is spent.

    Args:
        elapsed_s: Time since the search began, in [s].
        spent_J: Energy spent so far, in [J].
        e_bound_J: The budget E_bound, in [J].
    """
    if spent_J <= 0.0 or elapsed_s <= 0.0:
        return None
    return elapsed_s * max(e_bound_J - spent_J, 0.0) / spent_J


def _clock(seconds: float | None) -> str:
    """``h:mm:ss`` of a duration, ``-:--:--`` when unknown."""
    if seconds is None:
        return "-:--:--"
    whole = round(seconds)
    return f"{whole // 3600}:{whole // 60 % 60:02d}:{whole % 60:02d}"


@contextmanager
def search_progress(e_bound: float) -> Iterator[Callable[[int, float], None]]:
    """A bar over the energy budget for one search, fed as ``progress(iteration, energy_left)``.

    :func:`etsearch.search.loop.run_search` calls it after every move, the initial tour's
    included (``iteration`` 0 there). The label counts both kinds of move, the bar fills with
    the energy spent out of ``e_bound`` [J] and the ETA is the time until the budget would be
    spent at the run's average rate so far (:func:`budget_eta_s`; the search may stop sooner,
    when no move is affordable).

    Args:
        e_bound: The scenario's energy budget E_bound in [J].

    Yields:
        ``progress(iteration, energy_left_J)``.
    """
    import time

    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    columns = (
        SpinnerColumn(),
        TextColumn("{task.description}"),
        BarColumn(bar_width=16),
        TimeElapsedColumn(),
        TextColumn("ETA {task.fields[eta]}"),
    )
    enabled = progress_enabled()
    with Progress(*columns, console=progress_console(), transient=True, disable=not enabled) as bar:
        total = max(float(e_bound), 1e-12)
        task = bar.add_task("search: measuring the start node", total=total, eta=_clock(None))
        counts = {"initial": 0, "search": 0}
        began = time.monotonic()

        def progress(iteration: int, energy_left: float) -> None:
            counts["initial" if iteration == 0 else "search"] += 1
            spent = min(max(e_bound - energy_left, 0.0), total)
            label = search_label(counts["initial"], counts["search"], energy_left, e_bound)
            eta = _clock(budget_eta_s(time.monotonic() - began, spent, e_bound))
            # Drawn at once: a move can take less than the 0.1 s between automatic refreshes.
            bar.update(task, completed=spent, description=label, eta=eta, refresh=True)

        yield progress


def load(path: str, overrides: list[str] | None = None, seed: int | None = None) -> Scenario:
    items = list(overrides or [])
    if seed is not None:
        items.append(f"seed={seed}")
    from etsearch.config.scenario import load_scenario  # imported on use: --help stays fast

    return load_scenario(path, items)


def write_json_atomic(path: Path, obj: Any) -> None:
    """Write JSON so that an interrupted run never leaves a half-written file.

    Mode 0644 under umask 022 (:func:`etsearch.files.atomic_write_json`). When the file cannot
    be written (the disk filled during the work, a quota, ``ulimit -f``), the JSON is kept
    elsewhere (:func:`etsearch.files.save_elsewhere`: the temporary folder, else home) and the
    error says where, so finished work is never lost.

    Raises:
        ArgumentError: ``path`` could not be written; the message names where the JSON went.
    """
    try:
        atomic_write_json(path, obj)
    except OSError as exc:
        text = (json.dumps(obj, indent=2) + "\n").encode("utf-8")
        kept = save_elsewhere(path.name, text)
        if kept is not None:
            where = f"it is saved in {kept}"
        else:  # no file at all can be written: the last place left is standard output
            typer.echo(text, nl=False)
            where = "no file could be written anywhere, so it is printed on standard output"
        raise ArgumentError(
            f"--out {str(path.parent)!r}: {path.name} cannot be written "
            f"({exc.strerror or exc}); {where}"
        ) from exc


def strict_json(obj: Any, what: str) -> str:
    """``obj`` as indented JSON, refusing NaN and infinities (which are not JSON).

    Raises:
        ArgumentError: A value is not finite; the message names its key and ``what``.
    """
    try:
        return json.dumps(obj, indent=2, allow_nan=False)
    except ValueError:
        key, value = _first_non_finite(obj, "")
        raise ArgumentError(
            f"{what}: {key or 'a value'} is {value}, not a number; the inputs are outside "
            "what the model can compute"
        ) from None


def _first_non_finite(obj: Any, where: str) -> tuple[str, Any]:
    """The dotted key of the first NaN or infinity in ``obj`` (``("", None)`` if none)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return where, obj
    items = (
        obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, list) else ()
    )
    for key, value in items:
        found = _first_non_finite(value, f"{where}.{key}" if where else str(key))
        if found[0]:
            return found
    return "", None


def choice_option(choices: type[E], name: str, *, help: str) -> Any:
    """A ``typer.Option`` that takes one of ``choices``' values and passes on the member.

    The parameter is annotated with the enum itself, so Typer makes it a ``click.Choice``:
    ``--help`` lists the values (``[analytic|mujoco]``), shells complete them (after
    ``etsearch --install-completion``), and any other value is a usage error (exit code 2)
    naming the value and the choices.

    Args:
        choices: The enum of :mod:`etsearch.choices` the option takes; the parameter's
            annotation must be this enum (or the enum or ``None``).
        name: The option's flag, e.g. ``"--backend"``.
        help: The option's help text.
    """
    del choices  # the annotation carries the enum; the argument documents the call site
    return typer.Option(name, help=help, case_sensitive=True)


#: Where jobs run (``sweep``, ``energy matrix``, ``bench policies``).
ExecutorOption = Annotated[
    Executor, choice_option(Executor, "--executor", help="local (processes here) or ray.")
]
#: The Ray cluster to use with ``--executor ray``.
AddressOption = Annotated[
    str | None,
    typer.Option("--address", help="Ray cluster address (HEAD:6379 or auto); default: local."),
]


def print_figures(result: dict[str, Any], as_json: bool) -> None:
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            console.print(f"{key}: {value}")


def default_scenario() -> Path:
    from etsearch.assets import scenario_path

    return scenario_path("paper")
