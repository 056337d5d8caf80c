"""The ``slow`` marker: registered, and run by default (CI runs every test).

The quick loop while editing is ``python -m pytest -m "not slow"``: it deselects every test whose
call takes over 10 s on a loaded 2-core machine, and every test of a module fixture whose set-up
takes over 10 s (marking only some of its users would move the set-up, not save it). A plain
``python -m pytest`` (what ``.ci/run`` runs) still runs them all, because nothing in pyproject's
addopts deselects a marker.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _pytest_ini() -> dict[str, object]:
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    return dict(pyproject["tool"]["pytest"]["ini_options"])


def test_the_slow_marker_is_registered(pytestconfig: pytest.Config) -> None:
    # --strict-markers turns an unregistered @pytest.mark.slow into a collection error.
    names = [line.split(":", 1)[0].strip() for line in pytestconfig.getini("markers")]
    assert "slow" in names
    assert "--strict-markers" in _pytest_ini()["addopts"]  # type: ignore[operator]


def test_nothing_deselects_the_slow_tests_by_default() -> None:
    addopts = " ".join(_pytest_ini()["addopts"])  # type: ignore[arg-type]
    assert "-m" not in addopts.split() and "slow" not in addopts
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    assert "python -m pytest\n" in ci and "not slow" not in ci
