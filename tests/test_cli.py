"""The command line: contracts (command names, JSON keys), one-line errors and exit codes."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from etsearch import scenario_path

PAPER = str(scenario_path("paper"))
SPACE_KEYS = [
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
]


def etsearch(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "etsearch", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
        check=False,
    )


def test_console_script_is_installed() -> None:
    exe = shutil.which("etsearch")
    assert exe is not None, "the etsearch console script is not on PATH"
    out = subprocess.run([exe, "--version"], capture_output=True, text=True, check=False)
    assert out.returncode == 0
    assert out.stdout.startswith("etsearch ")


def test_space_json_has_the_contract_keys_with_the_papers_values() -> None:
    out = etsearch("space", PAPER, "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert list(report)[: len(SPACE_KEYS)] == SPACE_KEYS
    printed = {
        "r_V": 1.716,
        "r_T": 1.606,
        "r_Vr": 2.044,
        "r_Tr": 2.138,
        "theta1_deg": 16.77,
        "theta2_deg": 17.95,
        "L_VT_min": 4.182,
        "L_M_min": 2.829,
        "L_M_max": 2.925,
        "d": 0.064,
        "Z_max": 2.47,
        "Z_min_op": 1.265,
        "Z_max_op": 1.972,
    }
    for key, value in printed.items():
        assert report[key] == pytest.approx(
            value, abs=1e-2 if key.endswith("deg") or key == "Z_max" else 1e-3
        ), key
    assert isinstance(report["nodes_ideal"], int)
    assert 0 < report["nodes_realistic"] <= report["nodes_ideal"]
    assert report["table_a1"]["r_V"] == pytest.approx(1.7238, abs=1e-4)


def test_space_table() -> None:
    out = etsearch("space", PAPER)
    assert out.returncode == 0, out.stderr
    assert "nodes_realistic" in out.stdout and "1.7238" in out.stdout


def test_validate_ok() -> None:
    out = etsearch("validate", PAPER)
    assert out.returncode == 0, out.stderr
    assert "ok" in out.stdout


@pytest.mark.parametrize(
    ("content", "pattern"),
    [
        ("name: x\nenergy: {e_bound: -5}\n", "energy.e_bound = -5"),
        ("name: x\nspace: {L_M: 3.5}\n", "space.L_M = 3.5 m is outside eq. (73)"),
        ("name: x\nspace: {grid_resolution: 0}\n", "space.grid_resolution = 0"),
        ("name: x\nspace: [1, 2\n", "malformed YAML at line"),
        ("name: x\nbogus: 1\n", "unknown key 'bogus'"),
        ("name: x\npolicy: {k_sd: .nan}\n", "policy.k_sd = nan: Input should be a finite number"),
    ],
)
@pytest.mark.parametrize("command", ["validate", "space", "run"])
def test_bad_scenarios_give_one_line_and_exit_2(
    tmp_path: Path, command: str, content: str, pattern: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(content, encoding="utf-8")
    out = etsearch(command, str(path), cwd=tmp_path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith("etsearch: error: ")
    assert pattern in lines[0]
    assert "Traceback" not in out.stderr + out.stdout


def test_missing_file_exit_2(tmp_path: Path) -> None:
    out = etsearch("validate", str(tmp_path / "missing.yaml"))
    assert out.returncode == 2
    assert "scenario file not found" in out.stderr
    assert "Traceback" not in out.stderr


def test_bad_override_exit_2() -> None:
    out = etsearch("validate", PAPER, "--set", "policy.k_est=-3")
    assert out.returncode == 2
    assert "policy.k_est = -3" in out.stderr


def test_usage_error_exit_2() -> None:
    out = etsearch("space")
    assert out.returncode == 2
    out = etsearch("frobnicate")
    assert out.returncode == 2


FAST = ["--set", "space.grid_resolution=0.05", "--set", "energy.samples=32"]
RESULT_KEYS = [
    "iterations",
    "path",
    "final_node",
    "final_position",
    "final_N",
    "global_min_N",
    "reached_global_min",
    "energy_budget_J",
    "energy_used_J",
    "avg_dis_new_m",
    "stop_reason",
]


def test_backend_flag_overrides_the_scenarios_backend(tmp_path: Path) -> None:
    """paper.yaml runs in MuJoCo by default; --backend analytic gives the fast surrogate."""
    out = etsearch(
        "run",
        "paper",
        "--backend",
        "analytic",
        "--no-plot",
        "--json",
        *FAST,
        "--out",
        str(tmp_path),
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["backend"] == "analytic"


def test_run_writes_result_json_and_a_plot(tmp_path: Path) -> None:
    fig22 = str(scenario_path("paper_fig22"))
    out_dir = tmp_path / "out"
    out = etsearch("run", fig22, "--out", str(out_dir), "--seed", "3", "--json", *FAST)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert json.loads((out_dir / "result.json").read_text()) == report
    for key in RESULT_KEYS:
        assert key in report, key
    assert next(iter(report)) == "schema_version" and report["schema_version"] == 1
    assert report["seed"] == 3
    for rec in report["path"]:
        assert {"index", "position", "N", "energy_left_J"} <= set(rec)
    png = (out_dir / "path.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert not list(out_dir.glob("*.tmp"))
    assert "reached global minimum" in out.stderr  # the summary table
    # Same scenario and seed: the same result.json, byte for byte.
    again = tmp_path / "again"
    assert (
        etsearch("run", fig22, "--out", str(again), "--seed", "3", "--no-plot", *FAST).returncode
        == 0
    )
    assert (again / "result.json").read_bytes() == (out_dir / "result.json").read_bytes()


def test_run_summary_without_json(tmp_path: Path) -> None:
    out = etsearch(
        "run", str(scenario_path("paper_fig22")), "--out", str(tmp_path), "--no-plot", *FAST
    )
    assert out.returncode == 0, out.stderr
    assert "Avg_Dis_new" in out.stdout and "stop reason" in out.stdout


def test_energy_one_move_json() -> None:
    out = etsearch(
        "energy", "--from", "-0.30", "0.05", "1.20", "--to", "-0.45", "0.45", "1.20", "--json"
    )
    assert out.returncode == 0, out.stderr
    move = json.loads(out.stdout)
    for key in (
        "energy_J",
        "settling_s",
        "q_initial",
        "q_final",
        "peak_speed_rad_s",
        "exceeds_speed_limit",
    ):
        assert key in move
    assert move["energy_J"] > 0 and len(move["q_initial"]) == 6
    paper = json.loads(
        etsearch(
            "energy",
            "--from",
            "-0.30",
            "0.05",
            "1.20",
            "--to",
            "-0.45",
            "0.45",
            "1.20",
            "--model",
            "paper",
            "--tau-delay",
            "0.4",
            "--json",
        ).stdout
    )
    assert paper["model"] == "paper" and paper["energy_J"] > 1e9
    assert paper["tau_delay_s"] == pytest.approx(0.4)


def test_energy_errors_exit_2() -> None:
    out = etsearch("energy", "--from", "5", "0", "1", "--to", "1", "0", "1")
    assert out.returncode == 2 and "no IK solution" in out.stderr and "Traceback" not in out.stderr
    assert etsearch("energy", "--from", "1", "0", "1").returncode == 2
    assert (
        etsearch(
            "energy", "--from", "1", "0", "1.5", "--to", "1.1", "0", "1.5", "--model", "x"
        ).returncode
        == 2
    )


def test_energy_table1_json_contract() -> None:
    out = etsearch("energy", "table1", "--json")
    assert out.returncode == 0, out.stderr
    table = json.loads(out.stdout)
    assert {"tau_in", "band", "model", "rows"} <= set(table)
    assert [r["tau_delay"] for r in table["rows"]] == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    for row in table["rows"]:
        assert {"tau_delay", "energy_J", "settling_s"} <= set(row)
    assert table["gravity"] == "balanced"
    full = json.loads(
        etsearch("energy", "table1", "--gravity", "full", "--model", "paper", "--json").stdout
    )
    assert 0.4 < full["optimal_tau_delay"] < 0.8


def test_energy_drive_train_json_and_table() -> None:
    out = etsearch("energy", "drive-train", "--preset", "irb4600", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["passed"] is True and report["payload_kg"] == 45.0
    assert report["torque"]["peak_margin"][1] == pytest.approx(3.74, abs=0.01)
    assert max(report["speed"]["over_max"]) == pytest.approx(0.90, abs=0.01)
    default = etsearch("energy", "drive-train")  # the default scenario's motors: irb4600
    assert default.returncode == 0, default.stderr
    assert "irb4600: passes the checks (a)-(c)" in default.stdout
    paper = etsearch("energy", "drive-train", "--preset", "table_a4")
    assert paper.returncode == 0, paper.stderr
    assert "table_a4: no rating, so the checks (a)-(c) pass trivially" in paper.stdout
    weak = etsearch("energy", "drive-train", "--preset", "irb4600", "--set", "energy.motors.r=1450")
    assert weak.returncode == 0, weak.stderr
    assert "irb4600: fails the checks (a)-(c)" in weak.stdout
    bad = etsearch("energy", "drive-train", "--preset", "frobnicate")
    assert bad.returncode == 2 and "'frobnicate' is not one of 'table_a4', 'irb4600'" in bad.stderr


def test_validate_refuses_motors_that_cannot_hold_the_arm(tmp_path: Path) -> None:
    path = tmp_path / "weak.yaml"
    path.write_text(
        "name: weak\nenergy:\n  motors: {preset: irb4600, T_rated: 1.0, T_peak: 2.0}\n",
        encoding="utf-8",
    )
    out = etsearch("validate", str(path), cwd=tmp_path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith("etsearch: error: ")
    assert (
        "energy.motors.T_peak = [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]: joint 2 needs at least" in lines[0]
    )
    assert "N·m at the motor to hold the arm (gravity 1 425 N·m / r = 185)" in lines[0]
    assert "Traceback" not in out.stderr + out.stdout
    path.write_text("name: weak\nenergy:\n  motors: {T_rated: 5.0, T_peak: 4.0}\n")
    out = etsearch("validate", str(path), cwd=tmp_path)
    assert out.returncode == 2
    assert (
        "energy.motors.T_peak = [4.0, 4.0, 4.0, 4.0, 4.0, 4.0]: every value must be >= T_rated"
        in out.stderr
    )


@pytest.mark.slow
def test_bench_energy_prints_the_four_figures() -> None:
    out = etsearch("--progress", "bench", "energy", "--json", "--targets", "300", "--repeats", "1")
    assert out.returncode == 0, out.stderr
    # A bar with its count and ETA on stderr (forced: stderr is a pipe here), none on stdout.
    assert re.search(r"energy row: timed steps.*\d+/\d+.*ETA", out.stderr), out.stderr[-400:]
    figures = json.loads(out.stdout)
    for key in ("row_s", "floor_s", "ratio", "max_rel_error"):
        assert figures[key] > 0
    assert figures["ratio"] == pytest.approx(figures["row_s"] / figures["floor_s"])
    assert figures["max_rel_error"] < 5e-3
    assert figures["targets"] == 300


def test_bench_search_prints_its_figures() -> None:
    fig22 = str(scenario_path("paper_fig22"))
    out = etsearch("--progress", "bench", "search", fig22, "--json", "--decisions", "5", *FAST)
    assert out.returncode == 0, out.stderr
    assert re.search(r"timed decisions.*5/5.*ETA", out.stderr), out.stderr[-400:]
    assert "one run: % of the budget spent" in out.stderr
    figures = json.loads(out.stdout)
    assert figures["decision_ms"] > 0 and figures["run_s"] > 0
    assert figures["explored"] == 50 or figures["explored"] == figures["nodes"]
    assert figures["policy"] == "paper"


def test_bench_search_times_the_scenarios_policy() -> None:
    fig22 = str(scenario_path("paper_fig22"))
    args = ["--json", "--decisions", "3", "--set", "policy.name=safe_bo"]
    out = etsearch("bench", "search", fig22, *args, *FAST)
    assert out.returncode == 0, out.stderr
    figures = json.loads(out.stdout)
    assert figures["policy"] == "safe_bo" and figures["decision_ms"] > 0


def test_an_interrupted_write_leaves_no_result_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from etsearch.cli import _common as cli

    target = tmp_path / "result.json"
    cli.write_json_atomic(target, {"a": 1})
    before = target.read_bytes()

    def broken(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    import etsearch.files

    # interrupted after the new bytes went to the temporary file, before the rename
    monkeypatch.setattr(etsearch.files.os, "fsync", broken)
    with pytest.raises(KeyboardInterrupt):
        cli.write_json_atomic(target, {"a": 2})
    assert target.read_bytes() == before  # the old file is intact, no partial file replaced it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_tables_keep_their_header_words_whole_at_80_columns() -> None:
    from rich.console import Console

    from etsearch.cli._common import TableConsole
    from etsearch.cli.robots import _robots_table
    from etsearch.robot.arms import ROBOT_MODELS, robot_info

    rows = [robot_info(name, samples=8) for name in ROBOT_MODELS]
    words = {w for column in _robots_table(rows).columns for w in str(column.header).split()}

    def shown(console: Console) -> list[str]:
        console.print(_robots_table(rows))
        return console.export_text().splitlines()[1:]  # the title names robot.model too

    plain = shown(Console(width=80, record=True))
    assert not all(any(w in line for line in plain) for w in words)  # Rich alone cuts one
    lines = shown(TableConsole(width=80, record=True))
    missing = [w for w in words if not any(w in line for line in lines)]
    assert missing == [] and max(len(line) for line in lines) <= 80
    wide = shown(TableConsole(width=200, record=True))
    assert any("model reach" in line for line in wide)  # a table that fits is left alone
