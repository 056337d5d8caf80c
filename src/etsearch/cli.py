"""The ``etsearch`` command line.

Every deliberate error (:class:`~etsearch.errors.EtsearchError`) is printed as one line on
standard error and exits with code 2; usage errors also exit with 2.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from etsearch._version import __version__
from etsearch.errors import EtsearchError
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
) -> None:
    """Energy-aware camera location search: a MuJoCo/Pinocchio testbed."""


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
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="Override a field: section.field=value.")
    ] = None,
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
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object.")] = False,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="Override a field: section.field=value.")
    ] = None,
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
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="Override a field: section.field=value.")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Also print the JSON to stdout.")] = False,
) -> None:
    """Run a scenario.

    This version builds the scenario's operational space and node grid and writes them to
    OUT/space.json. The search policy is not part of this version: no search result is written.
    """
    scenario = _load(file, set_, seed)
    with _err.status("building the operational space and the node grid"):
        report = space_report(scenario)
    _write_json_atomic(out / "space.json", report)
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    else:
        _out.print(_space_table(report))
    _err.print(
        f"wrote {out / 'space.json'}. The camera-location search is not implemented in "
        f"etsearch {__version__}: no search was run and no result.json was written."
    )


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
