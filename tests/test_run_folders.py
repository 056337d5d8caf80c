"""A folder per run, ``runs/latest``, the scenario's name and file, and ``etsearch compare``."""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime
from pathlib import Path

import pytest

from etsearch import scenario_path
from etsearch.cli.run_dirs import new_run_dir, point_latest, run_folder_name
from etsearch.errors import ArgumentError
from test_cli import FAST, etsearch

WHEN = datetime(2026, 12, 25, 4, 15, 2, tzinfo=UTC)


def test_folder_names_carry_scenario_seed_and_utc_time() -> None:
    assert run_folder_name("paper", 3, WHEN) == "paper-s3-20261225-041502"
    assert run_folder_name("a b/../c", 0, WHEN) == "a_b_.._c-s0-20261225-041502"
    assert run_folder_name("...", 1, WHEN.replace(tzinfo=None)).startswith("run-s1-")


def test_runs_of_the_same_second_get_their_own_folders(tmp_path: Path) -> None:
    made = [new_run_dir("paper", 0, root=tmp_path, when=WHEN) for _ in range(3)]
    assert [p.name for p in made] == [
        "paper-s0-20261225-041502",
        "paper-s0-20261225-041502-2",
        "paper-s0-20261225-041502-3",
    ]
    assert all(p.is_dir() and not any(p.iterdir()) for p in made)


def test_a_runs_folder_that_is_a_file_is_refused(tmp_path: Path) -> None:
    (tmp_path / "runs").write_text("not a folder")
    with pytest.raises(ArgumentError, match="existing file"):
        new_run_dir("paper", 0, root=tmp_path / "runs")


def test_latest_is_swapped_atomically_and_a_real_folder_is_left_alone(tmp_path: Path) -> None:
    a, b = (new_run_dir("paper", s, root=tmp_path, when=WHEN) for s in (0, 1))
    assert point_latest(a, root=tmp_path) is None
    assert os.readlink(tmp_path / "latest") == a.name
    assert point_latest(b, root=tmp_path) is None
    assert (tmp_path / "latest").resolve() == b.resolve()
    assert not list(tmp_path.glob(".latest*"))
    (tmp_path / "latest").unlink()
    (tmp_path / "latest").mkdir()
    (tmp_path / "latest" / "result.json").write_text("{}")
    warning = point_latest(b, root=tmp_path)
    assert warning is not None and "not a link" in warning
    assert (tmp_path / "latest" / "result.json").read_text() == "{}"


@pytest.mark.slow
def test_runs_without_out_keep_each_result_and_compare_them(tmp_path: Path) -> None:
    first = etsearch("run", "paper_fig22", "--no-plot", *FAST, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert "final node first measured" in first.stdout
    second = etsearch("run", "paper_fig22", "--seed", "2", "--no-plot", *FAST, cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    runs = sorted(p for p in (tmp_path / "runs").iterdir() if not p.is_symlink())
    assert [p.name.split("-")[:2] for p in runs] == [["paper_fig22", "s0"], ["paper_fig22", "s2"]]
    latest = tmp_path / "runs" / "latest"
    assert latest.is_symlink() and latest.resolve() == runs[1].resolve()
    report = json.loads((runs[0] / "result.json").read_text())
    assert report["scenario_name"] == "paper_fig22"
    assert Path(report["scenario_file"]) == scenario_path("paper_fig22").resolve()
    assert Path(report["scenario_file"]).is_file()

    out = etsearch("compare", str(runs[0]), "runs/latest", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)["runs"]
    assert [r["seed"] for r in rows] == [0, 2]
    for r, run in zip(rows, runs, strict=True):
        result = json.loads((run / "result.json").read_text())
        for key in ("final_N", "regret_N", "energy_used_J", "final_first_visit"):
            assert r[key] == result[key], key
        assert r["moves"] == len(result["path"]) - 1
        assert r["energy_after_best_J"] == pytest.approx(result["energy_after_best_J"])
    table = etsearch("compare", str(runs[0]), str(runs[1]), "--plot", cwd=tmp_path)
    assert table.returncode == 0, table.stderr
    assert "final node first measured" in table.stdout and "run 2" in table.stdout
    assert (tmp_path / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_named_file_is_recorded_by_its_real_path(tmp_path: Path) -> None:
    out = etsearch(
        "run", str(scenario_path("paper_fig22")), "--out", "o", "--no-plot", *FAST, cwd=tmp_path
    )
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "o" / "result.json").read_text())
    assert "scenario_name" not in report
    assert Path(report["scenario_file"]) == scenario_path("paper_fig22").resolve()
    assert not (tmp_path / "runs").exists()


def test_a_run_that_fails_before_writing_leaves_no_folder(tmp_path: Path) -> None:
    out = etsearch(
        "run", "paper_fig22", "--record", str(tmp_path / "no" / "such" / "x.txt"), cwd=tmp_path
    )
    assert out.returncode == 2
    assert not [p for p in (tmp_path / "runs").iterdir()]


@pytest.mark.parametrize(
    ("args", "message"),
    [(["one"], "two or more runs"), (["nowhere", "nothing"], "nowhere")],
)
def test_compare_errors_are_one_line(tmp_path: Path, args: list[str], message: str) -> None:
    out = etsearch("compare", *args, cwd=tmp_path)
    assert out.returncode == 2
    assert out.stderr.startswith("etsearch: error:") and message in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
