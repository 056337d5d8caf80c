"""Sweeps: the bundled sweep files validate; a small sweep runs in parallel and summarises."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from etsearch import ScenarioError, load_scenario, scenarios_dir
from etsearch.sweep import load_sweep, run_sweep, sweep_table_markdown

SWEEPS = sorted((scenarios_dir() / "sweeps").glob("*.yaml"))


def test_the_papers_sweeps_ship() -> None:
    names = {p.stem for p in SWEEPS}
    assert {"fig22_e_threshold", "table2_k_est", "table3_k_sd"} <= names


@pytest.mark.parametrize("path", SWEEPS, ids=lambda p: p.stem)
def test_bundled_sweeps_validate(path: Path) -> None:
    cfg, scenario = load_sweep(path)
    assert len(cfg.seed_list()) >= 20
    for combo in cfg.combinations():
        overrides = [f"{k}={json.dumps(v)}" for k, v in {**cfg.set, **combo}.items()]
        load_scenario(scenario, overrides)


def _small_sweep(tmp_path: Path) -> Path:
    path = tmp_path / "small.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "scenario": str(scenarios_dir() / "paper_fig22.yaml"),
                "seeds": 3,
                "set": {
                    "space.grid_resolution": 0.05,
                    "energy.samples": 32,
                    "energy.e_bound": 8.0e6,
                },
                "vary": {"policy.k_sd": [5.0, 50.0]},
                "cache": False,
            }
        )
    )
    return path


def test_small_sweep_runs_and_summarises(tmp_path: Path) -> None:
    stages: set[str] = set()
    result = run_sweep(_small_sweep(tmp_path), workers=2, progress=lambda s, d, n: stages.add(s))
    assert stages == {"runs"}
    assert [row["policy.k_sd"] for row in result["rows"]] == [5.0, 50.0]
    for row in result["rows"]:
        assert row["runs"] == 3
        assert 0.0 <= row["reached_fraction"] <= 1.0
        assert row["iterations"] >= 0 and row["avg_dis_new_m"] >= 0
    assert len(result["runs"]) == 6
    # Parallel and serial sweeps agree run by run.
    serial = run_sweep(_small_sweep(tmp_path), workers=1)
    assert serial["runs"] == result["runs"]
    table = sweep_table_markdown(result)
    assert table.count("\n") == 4 and "Avg_Dis_new" in table


def test_sweep_cli_writes_the_table(tmp_path: Path) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "etsearch",
            "sweep",
            str(_small_sweep(tmp_path)),
            "--workers",
            "2",
            "--out",
            str(tmp_path / "o"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["rows"]
    assert (tmp_path / "o" / "sweep.json").is_file() and (tmp_path / "o" / "sweep.md").is_file()


@pytest.mark.parametrize(
    ("content", "pattern"),
    [
        ({"seeds": 2}, "scenario: Field required"),
        ({"scenario": "nope.yaml"}, "not found"),
        ({"scenario": "x.yaml", "bogus": 1}, "bogus: Extra inputs"),
        (
            {"scenario": str(scenarios_dir() / "paper_fig22.yaml"), "vary": {"policy.k_est": []}},
            "at least one value",
        ),
    ],
)
def test_bad_sweep_files(tmp_path: Path, content: dict, pattern: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(content))
    with pytest.raises(ScenarioError, match=pattern):
        load_sweep(path)


def test_bad_override_in_a_sweep_is_caught_before_running(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "scenario": str(scenarios_dir() / "paper_fig22.yaml"),
                "seeds": 1,
                "vary": {"policy.k_est": [-1.0]},
            }
        )
    )
    with pytest.raises(ScenarioError, match=r"policy\.k_est = -1\.0"):
        run_sweep(path, workers=1)
