"""Every notebook in notebooks/ is stored without outputs and runs top to bottom without error.

The kernel runs with ``ETSEARCH_NOTEBOOK_QUICK=1``: the notebooks then use reduced settings
(coarser grids, fewer seeds, smaller sweeps) so that all of them together take a few minutes.
"""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))

#: The environment variable the notebooks read to pick their reduced settings.
QUICK_ENV = "ETSEARCH_NOTEBOOK_QUICK"


#: Notebooks whose run takes under 10 s; every other notebook's run is marked ``slow``.
QUICK_NOTEBOOKS = frozenset({"03_operational_space.ipynb"})


def _run_params() -> list[object]:
    """One case per notebook; all but :data:`QUICK_NOTEBOOKS` marked ``slow``."""
    return [
        pytest.param(p, marks=() if p.name in QUICK_NOTEBOOKS else pytest.mark.slow)
        for p in NOTEBOOKS
    ]


def test_there_are_notebooks() -> None:
    assert NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_stored_without_outputs(path: Path) -> None:
    nb = nbformat.read(path, as_version=4)
    dirty = [
        i
        for i, c in enumerate(nb.cells)
        if c.cell_type == "code" and (c.get("outputs") or c.get("execution_count") is not None)
    ]
    assert not dirty, f"{path.name}: cells {dirty} hold outputs; clear them before committing"


@pytest.mark.parametrize("path", _run_params(), ids=lambda p: p.name)
def test_notebook_runs(path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(QUICK_ENV, "1")  # the kernel inherits it; monkeypatch restores it
    scratch = tmp_path / "tmp"  # the kernel's temporary folder: the notebook must leave it empty
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    errors = [
        o
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if o.output_type == "error"
    ]
    assert not errors
    # No stray reprs of matplotlib objects (a cell ending in fig.suptitle(...) shows Text(...)).
    stray = [
        o["data"]["text/plain"]
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if o.output_type == "execute_result"
        and re.match(r"\[?<?(Text|matplotlib|Figure|<Figure)", o["data"].get("text/plain", ""))
    ]
    assert not stray, f"{path.name}: stray outputs {stray}"
    left = [p.name for p in scratch.iterdir()]
    assert not left, f"{path.name} leaves temporary files behind: {left}"
