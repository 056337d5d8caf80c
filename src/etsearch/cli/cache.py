"""``etsearch cache info`` and ``etsearch cache clean``: what the cache holds, and removing it."""

from __future__ import annotations

import json
from typing import Annotated, Any

import typer
from rich.table import Table

from etsearch.cli import _common as ui
from etsearch.cli._common import JsonOption, app

cache_app = typer.Typer(
    help="The on-disk cache of energy matrices and truth maps ($ETSEARCH_CACHE).\n\n"
    "Example: etsearch cache info --json",
    no_args_is_help=True,
)
app.add_typer(cache_app, name="cache")


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000  # type: ignore[assignment]
    return f"{n} B"


def _age(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} d"


def _cache_report() -> dict[str, Any]:
    """``{"cache_dir", "files", "total_bytes", "entries": [...]}`` of the default cache folder."""
    from etsearch.cachefile import list_cache
    from etsearch.dynamics.energy_rows import default_cache_dir

    folder = default_cache_dir()
    entries = list_cache(folder)
    return {
        "cache_dir": str(folder),
        "files": len(entries),
        "total_bytes": sum(e.size_bytes for e in entries),
        "entries": [e.to_dict() for e in entries],
    }


@cache_app.command("info")
def cache_info(as_json: JsonOption = False) -> None:
    """List the cached files: kind, scenario key, status, size and age.

    Example: etsearch cache info --json
    """
    report = _cache_report()
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    table = Table(
        title=f"cache {report['cache_dir']}: {report['files']} files, "
        f"{_size(report['total_bytes'])}"
    )
    for col in ("kind", "key", "status", "size", "age", "nodes"):
        table.add_column(col, justify="right" if col in ("size", "age", "nodes") else "left")
    for e in report["entries"]:
        table.add_row(
            e["kind"],
            e["key"],
            e["status"] + (f" ({e['problem']})" if e["problem"] else ""),
            _size(e["size_bytes"]),
            _age(e["age_s"]),
            str(e["meta"].get("nodes", "")),
        )
    ui.console.print(table)


@cache_app.command("clean")
def cache_clean(
    older_than: Annotated[
        float | None,
        typer.Option(
            "--older-than",
            min=0.0,
            help="Delete only files last written more than DAYS days ago (default: every file).",
            metavar="DAYS",
        ),
    ] = None,
) -> None:
    """Delete cached files (all, or those older than --older-than DAYS); they are rebuilt.

    Example: etsearch cache clean --older-than 30
    """
    from etsearch.cachefile import clean_cache
    from etsearch.dynamics.energy_rows import default_cache_dir

    folder = default_cache_dir()
    removed = clean_cache(folder, older_than_s=(older_than or 0.0) * 86400.0)
    freed = sum(e.size_bytes for e in removed)
    ui.err_console.print(f"removed {len(removed)} file(s), {_size(freed)}, from {folder}")
