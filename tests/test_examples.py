"""Every file of examples/ runs: the custom policy through ``run`` and ``bench policies``, the
random masked agent and the short training loop on the Gymnasium environment."""

from __future__ import annotations

import json
import os
import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
SMALL = "space.grid_resolution=0.08"


def _etsearch(*args: str, cache: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "etsearch", *args],
        capture_output=True,
        text=True,
        cwd=EXAMPLES,  # the example policy is found from the working folder
        env={**os.environ, "ETSEARCH_CACHE": str(cache)},
        timeout=300,
        check=False,
    )


def test_the_example_policy_through_run(tmp_path: Path) -> None:
    out = tmp_path / "run"
    name = "cheapest_policy:CheapestFirst"
    proc = _etsearch(
        "run", "paper_fig22", "--set", f"policy.name={name}", "--set", SMALL,
        "--out", str(out), "--no-plot", cache=tmp_path / "cache",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["parameters"]["policy"] == name
    assert result["energy_used_J"] <= result["energy_budget_J"]


def test_the_example_policy_through_bench_policies(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    proc = _etsearch(
        "bench", "policies", "suite.yaml", "--seeds", "2", "--workers", "1",
        "--out", str(out), "--json", cache=tmp_path / "cache",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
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
