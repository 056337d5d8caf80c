"""Figures (etsearch plot, run --plots) and the progress helpers (--quiet, terminals only)."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from rich.console import Console

from etsearch import scenario_path
from etsearch.cli import _common as cli
from etsearch.cli import main
from etsearch.viz import figures as plotting
from etsearch.viz.figures import RESULT_FIGURES, PlotInputError

FIG22 = str(scenario_path("paper_fig22"))
COARSE = ("--set", "space.grid_resolution=0.06")
PNG = b"\x89PNG\r\n\x1a\n"


def etsearch(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "etsearch", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        env=env,
    )


def assert_pngs(paths: list[Path], folder: Path, names: tuple[str, ...]) -> None:
    assert [p.name for p in paths] == list(names)
    for name in names:
        data = (folder / name).read_bytes()
        assert data[:8] == PNG, name
        assert 5_000 < len(data) < 200_000, (name, len(data))


def assert_one_line_error(out: subprocess.CompletedProcess[str], *fragments: str) -> None:
    assert out.returncode == 2, out
    assert "Traceback" not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("etsearch: error: "), out.stderr
    for fragment in fragments:
        assert fragment in lines[0]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real short run of Figure 22's scenario on a 60 mm grid, with every figure."""
    folder = tmp_path_factory.mktemp("run")
    out = etsearch("run", FIG22, *COARSE, "--out", str(folder), "--plots")
    assert out.returncode == 0, out.stderr
    return folder


def test_run_stores_the_scenario_and_keeps_the_old_keys(run_dir: Path) -> None:
    report = json.loads((run_dir / "result.json").read_text())
    assert Path(report["scenario_file"]) == Path(FIG22).resolve()
    config = report["scenario_config"]
    assert config["space"]["grid_resolution"] == 0.06  # the override is in the resolved scenario
    assert config["name"] == report["scenario"] == "paper_fig22"
    for key in ("path", "iterations", "energy_used_J", "global_min_node", "backend", "nodes"):
        assert key in report


def test_run_plots_writes_every_figure(run_dir: Path) -> None:
    for name in RESULT_FIGURES:
        assert (run_dir / name).read_bytes()[:8] == PNG, name


def test_plot_writes_the_figures_of_a_result(run_dir: Path, tmp_path: Path) -> None:
    out = etsearch("plot", str(run_dir / "result.json"), "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    written = [Path(line) for line in out.stdout.split()]
    assert_pngs(written, tmp_path, RESULT_FIGURES)


def test_plot_result_api_returns_the_written_paths(run_dir: Path, tmp_path: Path) -> None:
    result = plotting.load_result(run_dir)  # the folder works as well as the file
    paths = plotting.plot_result(result, tmp_path, dpi=60)
    assert_pngs(paths, tmp_path, RESULT_FIGURES)


@pytest.mark.slow
def test_run_plot_and_no_plot_still_work(tmp_path: Path) -> None:
    plain, none = tmp_path / "plain", tmp_path / "none"
    assert etsearch("run", FIG22, *COARSE, "--out", str(plain)).returncode == 0
    assert sorted(p.name for p in plain.iterdir()) == ["path.png", "result.json"]
    assert etsearch("run", FIG22, *COARSE, "--out", str(none), "--no-plot").returncode == 0
    assert sorted(p.name for p in none.iterdir()) == ["result.json"]


def test_plot_without_scenario_config_needs_scenario(run_dir: Path, tmp_path: Path) -> None:
    report = json.loads((run_dir / "result.json").read_text())
    del report["scenario_config"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(report))
    assert_one_line_error(etsearch("plot", str(old)), "scenario_config", "--scenario")
    # The stored file without the run's --set override describes another grid: say so.
    assert_one_line_error(
        etsearch("plot", str(old), "--scenario", FIG22, "--out", str(tmp_path)), "nodes"
    )
    coarse = tmp_path / "coarse.yaml"
    text = Path(FIG22).read_text().replace("grid_resolution: 0.018", "grid_resolution: 0.06")
    coarse.write_text(text)
    out = etsearch("plot", str(old), "--scenario", str(coarse), "--out", str(tmp_path / "f"))
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in (tmp_path / "f").iterdir()) == sorted(RESULT_FIGURES)


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        (None, "file not found"),
        ("{not json", "not a JSON file"),
        ('{"a": 1}', "neither a result.json"),
        ('{"scenario": "x", "path": []}', "not a result.json"),
    ],
    ids=["missing", "not-json", "other-json", "incomplete"],
)
def test_plot_rejects_what_is_not_a_result(
    tmp_path: Path, content: str | None, fragment: str
) -> None:
    path = tmp_path / "result.json"
    if content is not None:
        path.write_text(content)
    assert_one_line_error(etsearch("plot", str(path)), fragment)


def test_load_result_raises_a_plot_input_error(tmp_path: Path) -> None:
    path = tmp_path / "x.json"
    path.write_text("[1, 2]")
    with pytest.raises(PlotInputError, match=r"not a result\.json"):
        plotting.load_result(path)


SWEEP = f"""
name: tiny
scenario: {FIG22}
seeds: 2
set:
  space.grid_resolution: 0.06
vary:
  policy.k_est: [10.0, 5.0, 1.0]
"""


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real sweep: 3 values of K_est x 2 seeds on the coarse grid, cache in a temp folder."""
    root = tmp_path_factory.mktemp("sweep")
    (root / "tiny.yaml").write_text(SWEEP)
    env = {**os.environ, "ETSEARCH_CACHE": str(root / "cache")}
    out = etsearch(
        "sweep", str(root / "tiny.yaml"), "--workers", "1", "--out", str(root / "o"), env=env
    )
    assert out.returncode == 0, out.stderr
    return root / "o"


@pytest.mark.slow
def test_plot_sweep_folder_summary_and_runs(sweep_dir: Path, tmp_path: Path) -> None:
    for target in (sweep_dir, sweep_dir / "sweep.json"):
        out = etsearch("plot", str(target), "--out", str(tmp_path))
        assert out.returncode == 0, out.stderr
        assert_pngs([Path(out.stdout.strip())], tmp_path, ("sweep_tiny.png",))
    # A stopped sweep has only runs.jsonl: the rows come from its finished runs.
    partial = tmp_path / "partial"
    partial.mkdir()
    (partial / "runs.jsonl").write_bytes((sweep_dir / "runs.jsonl").read_bytes())
    summary = plotting.load_sweep_result(partial)
    assert summary.vary == {"policy.k_est": [1.0, 5.0, 10.0]}
    assert sorted(r["runs"] for r in summary.rows) == [2, 2, 2]
    assert summary.source == str(partial / "runs.jsonl") and len(summary.runs) == 6
    (path,) = plotting.plot_sweep(summary, partial)
    assert path.name == "sweep_partial.png" and path.read_bytes()[:8] == PNG


def test_plot_sweep_two_fields_draws_heat_maps(tmp_path: Path) -> None:
    rows = [
        {
            "a": a,
            "b": b,
            "runs": 2,
            "iterations": a + len(b),
            "avg_dis_new_m": 0.05,
            "reached_fraction": 0.5,
            "energy_used_J": 1e6,
        }
        for a in (1.0, 2.0)
        for b in ("x", "y", "z")
    ]
    (path,) = plotting.plot_sweep(
        {"name": "two", "vary": {"a": [], "b": []}, "rows": rows}, tmp_path
    )
    assert path.read_bytes()[:8] == PNG


def test_plot_sweep_without_rows_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(PlotInputError, match="no rows"):
        plotting.plot_sweep({"name": "empty", "vary": {}, "rows": []}, tmp_path)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert_one_line_error(etsearch("plot", str(empty)), "no sweep.json")


def test_joint_responses_figure(tmp_path: Path) -> None:
    path = plotting.plot_joint_responses(tmp_path / "q1.png", tau_delays=(0.0, 0.5), dpi=50)
    assert path.read_bytes()[:8] == PNG


# --- progress ----------------------------------------------------------------------------------


@pytest.fixture
def terminal(monkeypatch: pytest.MonkeyPatch) -> io.StringIO:
    """Pretend stdout and stderr are terminals; what the bars draw lands in the buffer."""
    buffer = io.StringIO()
    monkeypatch.setattr(cli, "console", Console(file=io.StringIO(), force_terminal=True, width=100))
    monkeypatch.setattr(cli, "err_console", Console(file=buffer, force_terminal=True, width=100))
    monkeypatch.setitem(cli.STATE, "quiet", False)
    return buffer


def _drive() -> None:
    with cli.stage_progress() as update:
        for done in range(1, 6):
            update("energy", done, 5)
            update("render", done, 5)


def test_stage_progress_draws_bars_with_an_eta_on_a_terminal(terminal: io.StringIO) -> None:
    _drive()
    text = terminal.getvalue()
    assert "energy matrix rows" in text and "render" in text and "ETA" in text


def test_stage_progress_is_silent_when_quiet(terminal: io.StringIO) -> None:
    cli.STATE["quiet"] = True
    _drive()
    with cli.status("working"):
        pass
    assert terminal.getvalue() == ""


def test_stage_progress_is_silent_without_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    buffer = io.StringIO()
    monkeypatch.setattr(cli, "err_console", Console(file=buffer, force_terminal=False))
    monkeypatch.setitem(cli.STATE, "quiet", False)
    _drive()
    assert buffer.getvalue() == ""


def test_quiet_option_silences_a_sweep(
    terminal: io.StringIO, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ETSEARCH_CACHE", str(tmp_path / "cache"))
    (tmp_path / "tiny.yaml").write_text(SWEEP.replace("seeds: 2", "seeds: 1"))
    args = ["sweep", str(tmp_path / "tiny.yaml"), "--workers", "1", "--out", str(tmp_path / "o")]
    with pytest.raises(SystemExit) as exit_info:
        main(["--quiet", *args])
    assert exit_info.value.code == 0
    assert "ETA" not in terminal.getvalue() and "runs" not in terminal.getvalue().split("wrote")[0]
    assert cli.STATE["quiet"] is True
    with pytest.raises(SystemExit):
        main(args)  # without -q the root callback turns progress back on
    assert cli.STATE["quiet"] is False
    assert "ETA" in terminal.getvalue()


def test_plot_result_takes_a_true_n_map(run_dir: Path, tmp_path: Path) -> None:
    result = plotting.load_result(run_dir)
    nodes = int(result.result.nodes)
    paths = plotting.plot_result(result, tmp_path, true_n=[float(i) for i in range(nodes)], dpi=50)
    assert [p.name for p in paths] == list(RESULT_FIGURES)
    with pytest.raises(PlotInputError, match="true_n has shape"):
        plotting.plot_result(result, tmp_path, true_n=[1.0, 2.0])


def test_plot_search_without_true_n_draws_grey_nodes(run_dir: Path, tmp_path: Path) -> None:
    result = plotting.load_result(run_dir)
    scenario = plotting.scenario_from_result(result)
    positions = scenario.nodes().realistic_positions
    path = plotting.plot_search(result, positions, None, tmp_path / "grey.png", dpi=50)
    assert path.read_bytes()[:8] == PNG


def test_a_simulated_run_gets_the_energy_model_error_figure(run_dir: Path, tmp_path: Path) -> None:
    result = plotting.load_result(run_dir)
    with pytest.raises(PlotInputError, match="not a simulated run"):
        plotting.plot_energy_model_error(result, tmp_path / "e.png")
    # the same run as a simulated one would write it: an error on every move, shrinking
    run = result.result
    moves = len(run.path) - 1
    path = (
        run.path[0],
        *(replace(rec, energy_model_error=-0.25 * 0.8**k) for k, rec in enumerate(run.path[1:])),
    )
    params = run.parameters | {"online_correction": True, "energy_correction_scale": 1.33}
    simulated = replace(result, result=replace(run, path=path, parameters=params))
    paths = plotting.plot_result(simulated, tmp_path, dpi=60)
    names = (*RESULT_FIGURES, plotting.ENERGY_ERROR_FIGURE)
    assert_pngs(paths, tmp_path, names)
    assert moves > 3
