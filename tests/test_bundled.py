"""Bundled scenario, sweep and suite files: found by name from any folder; paths win over names."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from etsearch.assets import scenarios_dir
from etsearch.config.bundled import FileKind, bundled_files, resolve_file
from etsearch.config.scenario import load_scenario
from etsearch.errors import ScenarioError
from etsearch.experiments.policy_benchmark import load_suite
from etsearch.experiments.sweep import load_sweep


def test_every_yaml_file_is_listed_once_with_a_description() -> None:
    files = bundled_files()
    on_disk = sorted(scenarios_dir().glob("*.yaml")) + sorted(
        (scenarios_dir() / "sweeps").glob("*.yaml")
    )
    assert sorted(f.path for f in files) == sorted(p.resolve() for p in on_disk)
    names = [f.name for f in files]
    assert len(names) == len(set(names)), "bundled names must be unique across kinds"
    for f in files:
        assert f.description, f"{f.path.name} has no description or leading comment"
        assert "\n" not in f.description


def test_kinds_follow_the_top_level_keys() -> None:
    kinds = {f.name: f.kind for f in bundled_files()}
    assert kinds["paper"] is FileKind.SCENARIO
    assert kinds["fig22_e_threshold"] is FileKind.SWEEP
    assert kinds["policy_suite"] is FileKind.SUITE
    assert {f.kind for f in bundled_files(FileKind.SWEEP)} == {FileKind.SWEEP}


def test_names_resolve_from_any_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert load_scenario("paper").name == "paper"
    assert load_scenario("paper_fig22.yaml").name == "paper_fig22"
    cfg, scenario = load_sweep("fig22_e_threshold")
    assert cfg.name == "fig22_e_threshold"
    assert scenario == scenarios_dir().resolve() / "paper_fig22.yaml"
    assert load_suite("policy_suite")[0].name == "policy_suite"


def test_an_existing_path_wins_over_a_bundled_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    local = (scenarios_dir() / "paper.yaml").read_text(encoding="utf-8")
    (tmp_path / "paper").write_text(local.replace("\nname: paper\n", "\nname: my_local\n"))
    monkeypatch.chdir(tmp_path)
    assert load_scenario("paper").name == "my_local"
    assert resolve_file("paper", FileKind.SCENARIO) == Path("paper")


def test_a_name_of_another_kind_is_refused_with_the_kind() -> None:
    with pytest.raises(ScenarioError, match="'fig22_e_threshold' is a sweep file, not a scenario"):
        load_scenario("fig22_e_threshold")
    with pytest.raises(ScenarioError, match="is a scenario file, not a sweep"):
        load_sweep("paper")


def test_unknown_names_list_the_bundled_ones(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(
        ScenarioError, match="bundled scenarios: cell_lighting, panda_cell, paper, "
    ):
        load_scenario("papr")
    with pytest.raises(ScenarioError, match=r"bundled sweeps: .*table3_k_sd"):
        load_sweep("nope")
    with pytest.raises(ScenarioError, match="bundled suites: policy_suite"):
        load_suite("nope")
    # a path with folders is never looked up by name
    with pytest.raises(ScenarioError, match=r"^sub/paper: scenario file not found"):
        load_scenario("sub/paper")


@pytest.mark.parametrize(
    ("typed", "meant"),
    [("papr", "paper"), ("ur5cell", "ur5_cell"), ("paper_fig2.yml", "paper_fig22")],
)
def test_a_typo_gets_a_did_you_mean(
    typed: str, meant: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError, match=f"did you mean '{meant}'\\? bundled scenarios: "):
        load_scenario(typed)


def test_a_sweep_typo_gets_a_did_you_mean_and_a_far_name_none(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError, match="did you mean 'table2_k_est'"):
        load_sweep("table2_kest")
    with pytest.raises(ScenarioError) as far:
        load_scenario("zzz")
    assert "did you mean" not in str(far.value)


def test_a_suite_typo_gets_a_did_you_mean(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from etsearch.experiments.policy_benchmark import load_suite

    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError, match="did you mean 'policy_suite_tight'"):
        load_suite("policy_suite_tigth")


def test_scenarios_command_lists_them(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "etsearch", "scenarios", "--json"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    assert {r["name"] for r in rows} >= {"paper", "paper_fig22", "fig22_e_threshold"}
    assert set(rows[0]) == {"name", "kind", "path", "description"}
    out = subprocess.run(
        [sys.executable, "-m", "etsearch", "validate", "paper_fig22"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "paper_fig22: ok" in out.stdout
