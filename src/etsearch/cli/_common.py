"""What every command shares: the Typer apps, consoles, options, progress and file writing."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, TypeVar

import typer
from rich.console import Console

from etsearch._version import __version__
from etsearch.files import atomic_write_json

if TYPE_CHECKING:
    from etsearch.config.scenario import Scenario

E = TypeVar("E", bound=StrEnum)

app = typer.Typer(
    name="etsearch",
    help="Energy-aware camera location search: a MuJoCo/Pinocchio testbed.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


energy_app = typer.Typer(
    help="Motor energy of camera moves (section 4.4).", invoke_without_command=True
)
bench_app = typer.Typer(help="Benchmarks that print figures as JSON.", no_args_is_help=True)
app.add_typer(energy_app, name="energy")
app.add_typer(bench_app, name="bench")

console = Console()


err_console = Console(stderr=True)


#: Settings of the root callback that every command reads: ``quiet`` (``--quiet/-q``).
STATE: dict[str, Any] = {"quiet": False}


#: ``--set section.field=value``, repeatable, on every command that reads a scenario.
SetOption = Annotated[
    list[str] | None, typer.Option("--set", help="Override a field: section.field=value.")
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
) -> None:
    """Energy-aware camera location search: a MuJoCo/Pinocchio testbed."""
    STATE["quiet"] = quiet


#: Labels of the bars of :func:`stage_progress`, by stage name; other stages show their name.
STAGE_LABELS: dict[str, str] = {"energy": "energy matrix rows", "runs": "runs"}


def progress_enabled() -> bool:
    """Whether to draw progress: not ``--quiet``, and both stdout and stderr are terminals."""
    return not STATE["quiet"] and console.is_terminal and err_console.is_terminal


def no_progress(stage: str, done: int, total: int) -> None:
    """The callback of a quiet :func:`stage_progress`: draws nothing."""


@contextmanager
def stage_progress() -> Iterator[Callable[[str, int, int], None]]:
    """A progress callback ``update(stage, done, total)`` drawing one bar per stage on stderr.

    Each bar shows the count, the elapsed time and the estimated time left. Nothing is drawn
    under ``--quiet`` or when stdout or stderr is not a terminal (see :func:`progress_enabled`);
    the callback is then a no-op. Stage names are free: ``"energy"`` and ``"runs"`` get the
    labels of :data:`STAGE_LABELS`, any other stage is labelled with its name.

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
    with Progress(*columns, console=err_console, transient=True) as bar:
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
    with err_console.status(message):
        yield


def load(path: str, overrides: list[str] | None = None, seed: int | None = None) -> Scenario:
    items = list(overrides or [])
    if seed is not None:
        items.append(f"seed={seed}")
    from etsearch.config.scenario import load_scenario  # imported on use: --help stays fast

    return load_scenario(path, items)


def write_json_atomic(path: Path, obj: Any) -> None:
    """Write JSON so that an interrupted run never leaves a half-written file.

    Mode 0644 under umask 022 (:func:`etsearch.files.atomic_write_json`).
    """
    atomic_write_json(path, obj)


def complete_choices(choices: type[StrEnum]) -> Callable[[str], list[str]]:
    """Shell completion of an option that takes one of ``choices``' values."""
    names = [c.value for c in choices]
    return lambda incomplete: [n for n in names if n.startswith(incomplete)]


def choice_option(choices: type[E], name: str, *, help: str) -> Any:
    """A ``typer.Option`` that takes one of ``choices``' values and passes on the member.

    ``--help`` lists the values (``[analytic|mujoco]``) and shells complete them; any other
    value is a usage error (exit code 2) naming the value and the choices.

    Args:
        choices: The enum of :mod:`etsearch.choices` the option takes.
        name: The option's flag, e.g. ``"--backend"``.
        help: The option's help text.
    """
    names = [c.value for c in choices]

    def parse(value: Any) -> E:
        if isinstance(value, choices):
            return value
        try:
            return choices(value)
        except ValueError:
            raise typer.BadParameter(f"{value!r}; choose one of {', '.join(names)}") from None

    return typer.Option(
        name,
        parser=parse,
        metavar=f"[{'|'.join(names)}]",
        autocompletion=complete_choices(choices),
        help=help,
    )


def print_figures(result: dict[str, Any], as_json: bool) -> None:
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            console.print(f"{key}: {value}")


def default_scenario() -> Path:
    from etsearch.assets import scenario_path

    return scenario_path("paper")
