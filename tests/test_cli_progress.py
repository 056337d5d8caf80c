"""Progress on stderr: when it is drawn, and that it says something in every stage."""

from __future__ import annotations

import io
import re
import subprocess
import sys
from pathlib import Path

import pytest
from rich.console import Console

from etsearch import scenario_path
from etsearch.cli import _common as ui
from helpers import write_small_sweep

QUICK = ["--set", "space.grid_resolution=0.06", "--set", "policy.max_iterations=5"]
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def _etsearch(*args: str) -> subprocess.CompletedProcess[str]:
    """Run the CLI with stdout and stderr both pipes (neither is a terminal)."""
    done = subprocess.run(
        [sys.executable, "-m", "etsearch", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    return subprocess.CompletedProcess(done.args, done.returncode, done.stdout,
                                       ANSI.sub("", done.stderr))  # fmt: skip


@pytest.mark.parametrize(
    ("quiet", "forced", "stderr_tty", "expected"),
    [
        (False, None, True, True),  # stdout may be a file: stderr alone decides
        (False, None, False, False),
        (True, None, True, False),
        (False, True, False, True),
        (False, False, True, False),
    ],
)
def test_when_progress_is_drawn(
    monkeypatch: pytest.MonkeyPatch,
    quiet: bool,
    forced: bool | None,
    stderr_tty: bool,
    expected: bool,
) -> None:
    monkeypatch.setitem(ui.STATE, "quiet", quiet)
    monkeypatch.setitem(ui.STATE, "progress", forced)
    monkeypatch.setattr(ui, "console", Console(file=io.StringIO(), force_terminal=False))
    err = Console(file=io.StringIO(), force_terminal=stderr_tty)
    monkeypatch.setattr(ui, "err_console", err)
    assert ui.progress_enabled() is expected
    # A forced bar on a file is still drawn as on a terminal (so a log shows its updates).
    assert ui.progress_console().is_terminal is (expected or stderr_tty)


def test_quiet_and_progress_contradict() -> None:
    done = _etsearch("-q", "--progress", "validate", str(scenario_path("paper")))
    assert done.returncode == 2 and "--quiet and --progress contradict" in done.stderr


def test_the_search_bar_counts_the_initial_moves(tmp_path: Path) -> None:
    fig22 = str(scenario_path("paper_fig22"))
    done = _etsearch("--progress", "run", fig22, "--out", str(tmp_path), "--no-plot", *QUICK)
    assert done.returncode == 0, done.stderr
    labels = re.findall(r"search: (\d+) initial \+ (\d+) moves, [\d.e+]+ of 1e\+04 J left",
                        done.stderr)  # fmt: skip
    assert labels, done.stderr[-500:]
    # The initial tour shows before the first search move, and the search moves are counted.
    assert any(int(i) >= 1 and m == "0" for i, m in labels)
    assert max(int(m) for _, m in labels) >= 1
    assert "ETA" in done.stderr
    # Piped stderr and no --progress: no bar at all, only the summary.
    plain = _etsearch("run", fig22, "--out", str(tmp_path), "--no-plot", *QUICK)
    assert plain.returncode == 0 and "search:" not in plain.stderr


def test_a_sweep_shows_its_runs_with_an_eta(tmp_path: Path) -> None:
    sweep = str(write_small_sweep(tmp_path))
    done = _etsearch("--progress", "sweep", sweep, "--seeds", "1", "--workers", "1",
                     "--out", str(tmp_path / "o"), "--json")  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert re.search(r"runs .*\d+/2 .*ETA", done.stderr), done.stderr[-500:]
