"""Progress on stderr: when it is drawn, and that it says something in every stage."""

from __future__ import annotations

import io
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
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


def test_the_search_eta_is_the_whole_runs_rate_and_steady() -> None:
    assert ui.budget_eta_s(10.0, 0.0, 100.0) is None
    assert ui.budget_eta_s(30.0, 25.0, 100.0) == pytest.approx(90.0)  # 30 s × 75 J / 25 J
    assert ui.budget_eta_s(30.0, 120.0, 100.0) == 0.0
    # 40 moves of 10 J and 3 s, but moves 15-19 cost 1 J and 20 s each (revisits that measure
    # again): 205 s in all. From the tenth move on, the predicted end (elapsed + ETA) stays within
    # 0.5-1.7 times the true end; the rate of the last 30 s would predict up to 4 145 s.
    slow = range(15, 20)
    ends = np.cumsum([20.0 if k in slow else 3.0 for k in range(40)])
    spent = np.cumsum([1.0 if k in slow else 10.0 for k in range(40)])
    for k in range(9, 39):
        eta = ui.budget_eta_s(float(ends[k]), float(spent[k]), float(spent[-1]))
        assert eta is not None and 0.5 < (ends[k] + eta) / ends[-1] < 1.7, k
    assert ui._clock(None) == "-:--:--" and ui._clock(3725.4) == "1:02:05"
