"""Every file of examples/ runs: the custom policy through ``run`` and ``bench policies``, the
random masked agent and the short training loop on the Gymnasium environment."""

from __future__ import annotations

import json
import re
import runpy
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
SMALL = "space.grid_resolution=0.08"


def _etsearch(monkeypatch: pytest.MonkeyPatch, cache: Path, *args: str) -> int:
    """``etsearch ARGS`` in this process, from examples/ (where the example policy is found)."""
    from etsearch.cli.app import main

    monkeypatch.chdir(EXAMPLES)
    monkeypatch.setenv("ETSEARCH_CACHE", str(cache))
    with pytest.raises(SystemExit) as exit_:
        main(list(args))
    return int(exit_.value.code or 0)


def test_the_example_policy_through_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "run"
    name = "cheapest_policy:CheapestFirst"
    code = _etsearch(
        monkeypatch, tmp_path / "cache",
        "run", "paper_fig22", "--set", f"policy.name={name}", "--set", SMALL,
        "--out", str(out), "--no-plot",
    )  # fmt: skip
    assert code == 0
    result = json.loads((out / "result.json").read_text())
    assert result["parameters"]["policy"] == name
    assert result["energy_used_J"] <= result["energy_budget_J"]


def test_the_example_policy_through_bench_policies(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "bench"
    code = _etsearch(
        monkeypatch, tmp_path / "cache",
        "bench", "policies", "suite.yaml", "--seeds", "2", "--workers", "1",
        "--out", str(out), "--json",
    )  # fmt: skip
    assert code == 0
    bench = json.loads((out / "policies.json").read_text())
    assert bench["policies"] == ["paper", "random", "cheapest_policy:CheapestFirst"]
    rows = {r["policy"]: r for r in bench["rows"]}
    assert rows["cheapest_policy:CheapestFirst"]["runs"] == 2
    assert rows["cheapest_policy:CheapestFirst"]["budget_violations"]["mean"] == 0.0


def _example(
    name: str, args: list[str], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> str:
    monkeypatch.setattr(sys, "argv", [name, *args])
    runpy.run_path(str(EXAMPLES / name), run_name="__main__")
    return capsys.readouterr().out


def test_the_random_masked_agent(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("gymnasium")
    out = _example("random_agent.py", ["--episodes", "2", "--grid", "0.08"], capsys, monkeypatch)
    lines = out.splitlines()
    assert len(lines) == 2 and all(re.match(r"seed \d: final regret [\d.]+ N", li) for li in lines)


def test_the_training_loop_learns(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("gymnasium")
    args = ["--episodes", "20", "--test", "4", "--grid", "0.08"]
    out = _example("train_tabular.py", args, capsys, monkeypatch)
    found = dict(re.findall(r"(\w+) agent: mean final regret ([\d.]+) N, mean energy", out))
    assert set(found) == {"tabular", "random"}
    # trained, it is no worse than chance on the held-out seeds, for less energy
    energy = dict(re.findall(r"(\w+) agent: .*mean energy (\d+) J", out))
    assert float(found["tabular"]) <= float(found["random"])
    assert int(energy["tabular"]) < int(energy["random"])
