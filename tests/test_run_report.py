"""RunReport: the one owner of result.json writes and reads it with the same code."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from etsearch.choices import StopReason
from etsearch.cli import main
from etsearch.errors import PlotInputError
from etsearch.search.report import RunReport, load_run_report

FIG22 = "paper_fig22"
SMALL = "space.grid_resolution=0.06"


@pytest.fixture(scope="module")
def result_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The result.json of a real short analytic run (Figure 22's scenario, 60 mm grid)."""
    out = tmp_path_factory.mktemp("run")
    with pytest.raises(SystemExit) as exc:
        main(["-q", "run", FIG22, "--set", SMALL, "--out", str(out), "--no-plot"])
    assert exc.value.code in (0, None)
    return out / "result.json"


def test_a_real_result_round_trips_key_for_key_and_byte_for_byte(result_file: Path) -> None:
    text = result_file.read_text()
    data = json.loads(text)
    report = load_run_report(result_file)
    assert report.result.stop_reason in set(StopReason)
    again = report.to_dict()
    assert list(again) == list(data) and again == data
    assert json.dumps(again) == json.dumps(data)
    assert RunReport.from_dict(again) == report


def test_a_bad_stop_reason_is_refused_with_the_valid_ones(result_file: Path) -> None:
    data = json.loads(result_file.read_text())
    data["stop_reason"] = "bored"
    with pytest.raises(PlotInputError, match="stop_reason = 'bored' is not one of") as err:
        RunReport.from_dict(data, "x.json")
    message = str(err.value)
    assert "\n" not in message
    for reason in StopReason:
        assert repr(reason.value) in message


def test_a_missing_key_and_a_bad_path_entry_are_named(result_file: Path) -> None:
    data = json.loads(result_file.read_text())
    with pytest.raises(PlotInputError, match=r"missing iterations"):
        RunReport.from_dict({k: v for k, v in data.items() if k != "iterations"})
    data["path"][1]["move_energy_J"] = "x"
    with pytest.raises(PlotInputError, match=r"path\[1\] has move_energy_J = 'x'"):
        RunReport.from_dict(data)
