"""``etsearch bench invariants``: the counts are honest (each can be non-zero) and the contract."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from etsearch.bench import invariants as inv
from etsearch.cli.app import main
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.errors import ArgumentError
from etsearch.search.baselines import POLICY_NAMES

CONTRACT = ("budget_violations", "return_violations", "crashes", "nondeterministic", "runs_per_s")

#: E[i, j] = 10 |i - j| J over four nodes.
ROWS = EnergyRows(
    model=None,  # type: ignore[arg-type]
    configurations=np.zeros((4, 6)),
    matrix=np.array([[10.0 * abs(i - j) for j in range(4)] for i in range(4)]),
)


def _result(final: int, best: int, used: float, lefts: tuple[float, ...] = ()) -> SimpleNamespace:
    """A run that measured N = 1 at ``best`` and ended at ``final`` (N = 5 there)."""
    visits = [(best, 1.0)] + ([(final, 5.0)] if final != best else [])
    visits += [(final, 5.0)] * max(0, len(lefts) - len(visits))
    energies = list(lefts) + [0.0] * (len(visits) - len(lefts))
    return SimpleNamespace(
        final_node=final,
        best_explored_node=best,
        energy_budget_J=100.0,
        energy_used_J=used,
        path=[
            SimpleNamespace(index=i, N=n, energy_left_J=e, measured=True)
            for (i, n), e in zip(visits, energies, strict=True)
        ],
    )


def test_return_violated_by_hand() -> None:
    assert not inv.return_violated(_result(2, 2, used=100.0), ROWS)  # at its best node
    assert not inv.return_violated(_result(3, 1, used=80.0), ROWS)  # 20 J back, 20 J left
    assert inv.return_violated(_result(3, 1, used=81.0), ROWS)  # 20 J back, 19 J left
    assert inv.return_violated(_result(0, 3, used=75.0), ROWS)  # 30 J back, 25 J left


def test_budget_violated_by_hand() -> None:
    assert not inv.budget_violated(_result(0, 0, used=100.0, lefts=(100.0, 0.0)))  # type: ignore[arg-type]
    assert inv.budget_violated(_result(0, 0, used=100.5, lefts=(100.0,)))  # type: ignore[arg-type]
    # a path that dipped below zero on the way is a violation even if the total looks fine
    assert inv.budget_violated(_result(0, 0, used=90.0, lefts=(100.0, -1.0, 10.0)))  # type: ignore[arg-type]


def test_random_cases_cover_every_policy_and_are_seeded() -> None:
    a, b = inv.random_cases(20, seed=3), inv.random_cases(20, seed=3)
    assert a == b and a != inv.random_cases(20, seed=4)
    assert {c.policy for c in a} == set(POLICY_NAMES)
    # every configuration runs the guaranteed rule (the base scenario keeps the paper's)
    assert all("policy.return_reserve=always" in c.overrides for c in a)
    kinds = {
        json.loads(o.split("=", 1)[1])["kind"] for c in a for o in c.overrides if "field=" in o
    }
    assert kinds == {"two_minimum", "gaussians"}
    with pytest.raises(ArgumentError, match="--runs 0"):
        inv.random_cases(0)


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def report(cache: Path) -> inv.InvariantReport:
    return inv.bench_invariants(10, seed=1, reruns=2, cache_dir=cache, grids=(0.07,))


@pytest.mark.slow
def test_the_report_has_the_contract_keys_and_counts_every_run(
    report: inv.InvariantReport,
) -> None:
    out = report.to_dict()
    assert list(out)[: len(CONTRACT)] == list(CONTRACT)
    assert out["runs"] == 10 and out["reruns"] == 2 and out["runs_per_s"] > 0
    assert sum(p["runs"] for p in out["by_policy"].values()) == 10
    assert out["budget_violations"] == 0 and out["crashes"] == 0 and out["nondeterministic"] == 0
    for what in ("return_violations",):
        assert out[what] == sum(p[what] for p in out["by_policy"].values())
        assert len(out["examples"].get(what, [])) == min(5, out[what])


@pytest.mark.slow
def test_a_differing_rerun_is_counted(cache: Path, report: inv.InvariantReport) -> None:
    case = inv.random_cases(1, seed=1, grids=(0.07,))[0]
    fresh = inv.InvariantReport(runs=1, by_policy={case.policy: dict.fromkeys(CONTRACT[:4], 0)})
    inv._check_reruns(fresh, [case], {case.index: "{}"}, (str(cache), (0.07,)), None)
    assert fresh.nondeterministic == 1
    assert fresh.examples["nondeterministic"][0]["index"] == case.index


def test_a_crash_is_counted(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    def boom(*args: object, **kwargs: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(inv, "run_search", boom)
    out = inv.bench_invariants(3, seed=2, reruns=0, cache_dir=tmp_path, grids=(0.1,)).to_dict()
    assert out["crashes"] == 3 and "RuntimeError: boom" in out["examples"]["crashes"][0]["detail"]


def test_the_command_prints_the_json(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("ETSEARCH_CACHE", str(tmp_path))
    monkeypatch.setitem(inv.bench_invariants.__kwdefaults__, "grids", (0.1,))  # 5 nodes
    with pytest.raises(SystemExit) as exc:
        main(["bench", "invariants", "--runs", "3", "--reruns", "0", "--json"])
    assert exc.value.code == 0
    out = json.loads(capsys.readouterr().out)
    assert [k for k in CONTRACT if k in out] == list(CONTRACT) and out["runs"] == 3
    with pytest.raises(SystemExit) as exc:
        main(["bench", "invariants", "--runs", "0"])
    assert exc.value.code == 2
