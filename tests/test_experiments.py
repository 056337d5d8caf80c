"""Table 1: settling column within 0.05 s, the energy column's shape, the gravity U-shape."""

from __future__ import annotations

import itertools

import pytest

from etsearch.experiments.table1 import PAPER_TABLE1, TABLE1_SETTINGS, Table1Result, table1


@pytest.fixture(scope="module", params=["physical", "paper"])
def balanced(request: pytest.FixtureRequest) -> Table1Result:
    return table1(TABLE1_SETTINGS.with_overrides(motor_model=request.param))


def test_settling_column_matches_the_paper(balanced: Table1Result) -> None:
    assert [r.tau_delay for r in balanced.rows] == list(PAPER_TABLE1)
    for row in balanced.rows:
        assert row.settling_s == pytest.approx(row.paper_settling_s, abs=0.05)
    assert balanced.max_settling_error_s < 0.05
    assert balanced.tau_in == 0.01 and balanced.band == 0.03


def test_energy_falls_steeply_and_monotonically_without_gravity(balanced: Table1Result) -> None:
    e = [r.energy_J for r in balanced.rows]
    assert balanced.monotone
    assert all(a > b for a, b in itertools.pairwise(e))
    # From 0.2 s on the fall is close to 1/τ_delay² (the paper's own column falls as ~1/τ^1.5).
    assert e[1] / e[2] == pytest.approx(4.0, rel=0.1)
    assert e[1] / e[5] == pytest.approx(25.0, rel=0.1)
    assert balanced.ratio_E0_E02 > 50


def test_full_gravity_gives_a_u_shape_with_an_interior_optimum() -> None:
    result = table1(TABLE1_SETTINGS.with_overrides(motor_model="paper", gravity="full"))
    e = [r.energy_J for r in result.rows]
    assert not result.monotone
    assert min(e) < e[1] and min(e) < e[-1]
    assert result.interior_optimum
    assert 0.4 < result.optimal_tau_delay < 0.8
    assert result.optimal_energy_J <= min(e) * (1 + 1e-9)
    assert list(result.to_dict())[-3:] == [
        "optimal_tau_delay",
        "optimal_energy_J",
        "interior_optimum",
    ]


def test_the_json_keeps_its_keys_and_their_order(balanced: Table1Result) -> None:
    out = balanced.to_dict()
    assert list(out) == [
        "tau_in", "band", "model", "gravity", "regeneration", "reference", "P_initial",
        "P_final", "q_initial", "q_final", "rows", "monotone", "ratio_E0_E02",
        "paper_ratio_E0_E02", "max_settling_error_s",
    ]  # fmt: skip
    assert out["rows"][0] == balanced.rows[0].to_dict() and "breakdown_J" in out["rows"][0]


def test_physical_full_gravity_optimum_is_far_out_with_table_a4() -> None:
    # Table A4's motor inertia makes moving dear and holding cheap: the optimum is slow.
    result = table1(TABLE1_SETTINGS.with_overrides(motor_model="physical", gravity="full"))
    assert result.interior_optimum
    assert result.optimal_tau_delay > 5.0
