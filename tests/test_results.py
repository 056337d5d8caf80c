"""Typed results: what the worlds return, and the reports whose to_dict() is a JSON contract."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from functools import cache

import numpy as np
import pytest

from etsearch import load_scenario, scenario_path
from etsearch.bench.noise import NoiseBenchReport
from etsearch.cli.reports import energy_ratio_summary, outcome, run_summary_rows
from etsearch.errors import EtsearchError
from etsearch.experiments.policy_benchmark import METRICS, PolicyMetrics, run_metrics
from etsearch.experiments.sweep import SweepReport, SweepRow
from etsearch.search.loop import SearchSetup, analytic_world, run_search, setup_search
from etsearch.search.report import EnergyRatio, RunReport
from etsearch.search.world import MeasuredMove, Measurement, MoveOutcome
from etsearch.sim.move_control import SettleDetector


@cache
def _small() -> tuple[object, SearchSetup]:
    scenario = load_scenario(
        scenario_path("paper_fig22"), ["space.grid_resolution=0.06", "energy.e_bound=6e6"]
    )
    return scenario, setup_search(scenario)


def _measured(ratio: float) -> MeasuredMove:
    return MeasuredMove(
        energy_model_J=10.0,
        energy_measured_J=10.0 * ratio,
        energy_ratio=ratio,
        settling_s=0.5,
        settled=True,
        tracking_error_rad=1e-3,
        tau_delay_s=0.1,
        saturated=0.0,
        dwell_s=0.2,
        dwell_energy_J=0.1,
        sim_time_s=0.75,
        trajectory_t=np.zeros(0),
        trajectory_q=np.zeros((0, 6)),
    )


# --- the analytic world ------------------------------------------------------------------------


def test_analytic_world_returns_typed_results_and_keeps_no_history() -> None:
    scenario, setup = _small()
    world = analytic_world(scenario, setup)  # type: ignore[arg-type]
    m = world.measure(3, np.random.default_rng(0))
    assert isinstance(m, Measurement)
    assert m.node == 3
    assert np.isclose(m.N, world.true_n[3], rtol=0.2)  # estimator noise 2 %
    assert m.sigma_estimate is None and m.frames is None and m.summary is None
    outcome = world.move(3, 7)
    assert isinstance(outcome, MoveOutcome)
    assert outcome.energy_J == float(setup.rows.row(3)[7]) and outcome.measured is None
    assert tuple(world.moves) == () and tuple(world.measurements) == ()
    world.close()  # nothing to free, but the protocol has it


def test_the_loop_debits_what_the_world_returns() -> None:
    scenario, setup = _small()
    result = run_search(scenario, setup=setup)  # type: ignore[arg-type]
    moves = result.path[1:]
    assert moves and result.path[0].move_energy_J == 0.0
    for rec in moves:
        assert rec.move_energy_J == rec.energy_model_J  # analytic: the model's price
        assert rec.energy_measured_J is None and rec.sigma_estimate is None
    moved = sum(r.move_energy_J for r in moves)
    assert result.energy_used_J == pytest.approx(moved + result.final_observation_J)
    assert result.initial_moves + result.iterations == len(moves)


# --- the MuJoCo world -------------------------------------------------------------------------


def test_mujoco_world_returns_typed_results() -> None:
    from etsearch.sim.world import MujocoWorld

    scenario, setup = _small()
    field = analytic_world(scenario, setup).field  # type: ignore[arg-type]
    world = MujocoWorld(scenario, setup.positions, setup.configurations, setup.rows, field)  # type: ignore[arg-type]
    try:
        world.keep_frames()  # the frames are dropped unless a consumer asks for them
        world.begin(0)
        m = world.measure(0, np.random.default_rng(1))
        assert isinstance(m, Measurement) and m.frames is not None and m.node == 0
        assert m.N == m.frames.N and m.sigma_estimate == m.frames.sigma_estimate  # type: ignore[attr-defined]
        assert m.summary is not None
        assert dict(m.summary).items() >= m.frames.to_dict().items()  # type: ignore[attr-defined]
        assert {"marker_detected", "marker_error_m", "precision_m"} <= set(m.summary)
        assert list(world.measurements) == [m]
        outcome = world.move(0, 5)
        sim = outcome.measured
        assert sim is not None and list(world.moves) == [sim]
        # Debited: the measured drives' energy, with the model's standby and standstill terms
        # (which the plant does not simulate); the record compares the drives' parts.
        planned = setup.rows.model.energies(setup.configurations[0], setup.configurations[5])
        extra = float(planned.standby_J[0] + planned.standstill_J[0])
        assert extra > 0.0
        assert outcome.energy_J == pytest.approx(sim.energy_measured_J + extra, rel=1e-12)
        assert sim.energy_model_J == pytest.approx(float(setup.rows.row(0)[5]) - extra, rel=1e-12)
        assert sim.energy_ratio == pytest.approx(sim.energy_measured_J / sim.energy_model_J)
        assert sim.trajectory_q.shape[1] == 6 and sim.trajectory_t.size == sim.trajectory_q.shape[0]
        assert sim.sim_time_s == pytest.approx(sim.settling_s + sim.dwell_s)
    finally:
        world.close()


def _pixels(value: object) -> list[str]:
    """Where ``value`` (a measurement and what it holds) keeps an image array (ndim >= 2)."""
    found: list[str] = []
    stack: list[tuple[str, object]] = [("measurement", value)]
    while stack:
        name, item = stack.pop()
        if isinstance(item, np.ndarray):
            if item.ndim >= 2:
                found.append(name)
        elif isinstance(item, Mapping):
            stack += [(f"{name}[{k!r}]", v) for k, v in item.items()]
        elif isinstance(item, (list, tuple)):
            stack += [(f"{name}[{i}]", v) for i, v in enumerate(item)]
        elif dataclasses.is_dataclass(item) and not isinstance(item, type):
            stack += [(f"{name}.{f.name}", getattr(item, f.name)) for f in dataclasses.fields(item)]
    return found


def test_mujoco_run_keeps_no_frames_unless_asked() -> None:
    from etsearch.sim.world import MujocoWorld

    scenario = load_scenario(
        scenario_path("paper_fig22"),
        ["space.grid_resolution=0.06", "energy.e_bound=6e6", "policy.max_iterations=2"],
    )
    setup = setup_search(scenario)
    field = analytic_world(scenario, setup).field
    world = MujocoWorld(scenario, setup.positions, setup.configurations, setup.rows, field)  # type: ignore[arg-type]
    try:
        result = run_search(scenario, setup=setup, world=world)
        assert len(world.measurements) >= 2 and world.frames_kept == 0
        for m in world.measurements:  # the typed summaries stay, the pixel arrays do not
            assert m.frames is None and m.summary is not None and m.sigma_estimate is not None
            assert "marker_detected" in m.summary and _pixels(m) == []
        assert result.final_observation is not None
        # asked for, the newest measurement keeps its frames; older ones drop theirs
        world.keep_frames(1)
        first = world.measure(result.final_node, np.random.default_rng(1))
        assert first.frames is not None and _pixels(world.measurements[-1])
        second = world.measure(result.final_node, np.random.default_rng(2))
        assert world.measurements[-1] is second and second.frames is not None
        assert world.measurements[-2].frames is None and _pixels(world.measurements[-2]) == []
        assert world.measurements[-2].summary == first.summary
        world.keep_frames(0)  # asking never lowers what another consumer asked for
        assert world.frames_kept == 1
        with pytest.raises(EtsearchError, match="keep_frames count must be >= 0"):
            world.keep_frames(-1)
    finally:
        world.close()


def test_settle_detector_by_hand() -> None:
    q_b, dq = np.array([1.0, 0, 0, 0, 0, 0]), np.array([1.0, 0, 0, 0, 0, 0])
    det = SettleDetector(q_b, dq, band=0.05, hold_s=0.2, timeout_s=1.0)
    q = np.zeros((5, 6))
    # t = 0 (for the speed), then 10 % off (out), in the band since 0.2, 2 % over, 1 % under
    q[:, 0] = [0.5, 0.9, 0.97, 1.02, 0.99]
    assert not det.scan(q, 1, 0.1)  # held 0.2 s at t = 0.4: settled at 0.2
    assert det.settled and not det.stalled and det.t_settle == 0.2
    assert det.at_rest(q_b, np.zeros(6)) and not det.at_rest(q_b, np.full(6, 1e-3))
    assert not det.at_rest(np.full(6, 0.5), np.zeros(6))  # at rest, but outside the band
    late = SettleDetector(q_b, dq, band=0.05, hold_s=0.2, timeout_s=1.0)
    moving = np.zeros((11, 6))
    moving[:, 0] = np.linspace(0.0, 0.5, 11)
    assert late.scan(moving, 1, 0.1) and not late.settled and late.t_settle == 1.0
    # at rest 10 % short of the target from t = 0.1: stalled once that has lasted 0.2 s
    stuck = SettleDetector(q_b, dq, band=0.05, hold_s=0.2, timeout_s=1.0)
    still = np.zeros((6, 6))
    still[:, 0] = [0.8, 0.9, 0.9, 0.9, 0.9, 0.9]
    assert stuck.scan(still, 1, 0.1) and stuck.stalled and not stuck.settled
    assert stuck.t_settle == pytest.approx(0.2)
    # ... but not before the reference has arrived
    early = SettleDetector(q_b, dq, band=0.05, hold_s=0.2, timeout_s=1.0, end_min=10.0)
    assert not early.scan(still, 1, 0.1) and not early.stalled


# --- the reports --------------------------------------------------------------------------------


def test_energy_ratio_summary_by_hand() -> None:
    assert energy_ratio_summary([]) is None
    summary = energy_ratio_summary([_measured(1.02), _measured(0.98), _measured(1.10)])
    assert summary is not None
    assert summary.to_dict() == {"moves": 3, "min": 0.98, "median": 1.02, "max": 1.10}
    assert list(summary.to_dict()) == ["moves", "min", "median", "max"]


def test_run_summary_rows_show_the_energy_ratio_only_when_simulated() -> None:
    scenario, setup = _small()
    result = run_search(scenario, setup=setup)  # type: ignore[arg-type]
    rows = run_summary_rows(RunReport(result))
    assert rows[0][0] == "outcome"
    assert rows[1] == (
        "iterations",
        f"{result.iterations} (+{result.initial_moves} to initial nodes)",
    )
    assert "measured / model energy" not in dict(rows)
    report = RunReport(result, energy_ratio=EnergyRatio(moves=3, min=0.9, median=1.0, max=1.1))
    assert dict(run_summary_rows(report))["measured / model energy"] == (
        "1.0000 (min 0.9000, max 1.1000)"
    )
    # the nodes where the marker was not observable, only when there were some
    assert "marker not observable" not in dict(rows)
    blind = dataclasses.replace(result, unfit_nodes=(3, 7))
    assert dict(run_summary_rows(RunReport(blind)))["marker not observable"] == (
        "at 2 measured nodes (never a final node)"
    )


def test_policy_metrics_match_the_old_dict() -> None:
    scenario, setup = _small()
    result = run_search(scenario, setup=setup)  # type: ignore[arg-type]
    true_n = analytic_world(scenario, setup).true_n  # type: ignore[arg-type]
    with pytest.raises(EtsearchError, match="needs oracle_n or energy rows with the full matrix"):
        run_metrics(scenario, result, setup.rows, true_n)  # type: ignore[arg-type]
    oracle_n = float(true_n.min())  # what the oracle gives when the minimum is affordable
    metrics = run_metrics(scenario, result, setup.rows, true_n, oracle_n=oracle_n)  # type: ignore[arg-type]
    assert isinstance(metrics, PolicyMetrics)
    assert metrics.oracle_regret == result.final_true_N - oracle_n
    d = metrics.to_dict()
    assert tuple(d) == METRICS
    visited = {rec.index for rec in result.path}
    assert d["final_regret"] == result.regret_N
    assert d["best_regret"] == min(float(true_n[i]) for i in visited) - result.global_min_N
    assert d["iterations"] == float(result.iterations)
    assert d["images_total"] == float(len(result.path) + np.ceil(result.final_N))
    assert all(isinstance(v, float) for v in d.values())


def test_sweep_row_by_hand() -> None:
    runs = [
        {"iterations": 4, "avg_dis_new_m": 0.1, "reached_global_min": True,
         "ended_at_best_explored": True, "explored_nodes": 8, "energy_used_J": 100.0,
         "stop_reason": "converged"},
        {"iterations": 6, "avg_dis_new_m": 0.3, "reached_global_min": False,
         "ended_at_best_explored": True, "explored_nodes": 10, "energy_used_J": 300.0,
         "stop_reason": "no_affordable_move"},
    ]  # fmt: skip
    row = SweepRow.from_runs({"policy.k_sd": 5.0}, runs)
    assert row.to_dict() == {
        "policy.k_sd": 5.0,
        "runs": 2,
        "iterations": 5.0,
        "avg_dis_new_m": pytest.approx(0.2),
        "reached_fraction": 0.5,
        "ended_at_best_fraction": 1.0,
        "explored_nodes": 9.0,
        "energy_used_J": 200.0,
        "stop_reasons": {"converged": 1, "no_affordable_move": 1},
    }
    assert list(row.to_dict())[:2] == ["policy.k_sd", "runs"]  # the varied values first
    report = SweepReport(
        name="s",
        scenario="/x.yaml",
        seeds=(0, 1),
        vary={"policy.k_sd": (5.0,)},
        set={"space.grid_resolution": 0.06},
        rows=(row,),
        runs=tuple(runs),
    )
    d = report.to_dict()
    assert list(d) == ["name", "scenario", "seeds", "vary", "set", "rows", "runs"]
    assert d["vary"] == {"policy.k_sd": [5.0]} and d["seeds"] == [0, 1]
    assert json.loads(json.dumps(d))["rows"][0]["stop_reasons"] == {
        "converged": 1,
        "no_affordable_move": 1,
    }


def test_noise_bench_report_keeps_the_json_order() -> None:
    report = NoiseBenchReport(estimators={"a": {"mae": 1.0}}, groups={}, targets={}, config={})
    assert list(report.to_dict()) == ["estimators", "groups", "targets", "config"]
    assert report.to_dict()["estimators"] == {"a": {"mae": 1.0}}


def test_outcome_says_where_the_camera_ended_and_why_it_stopped() -> None:
    scenario, setup = _small()
    result = run_search(scenario, setup=setup)  # type: ignore[arg-type]
    true_n = np.array([9.2, 9.5, 12.4, 10.0, 30.0])
    missed = dataclasses.replace(
        result,
        final_true_N=12.4,
        global_min_N=9.2,
        reached_global_min=False,
        stop_reason="no_affordable_move",
    )
    assert outcome(missed, true_n) == (
        "3.2 frames above the best node (true N 12.4 against 9.2; 3 of 5 nodes are better); "
        "stopped because the energy left could pay for no further move"
    )
    assert outcome(missed).startswith("3.2 frames above the best node (true N 12.4 against 9.2)")
    hit = dataclasses.replace(
        missed, final_true_N=9.3, reached_global_min=True, stop_reason="converged"
    )
    assert outcome(hit) == (
        "at the global minimum (true N 9.3, within the tolerance of the best 9.2); stopped "
        "because only measured nodes were left to choose from"
    )
    early = dataclasses.replace(hit, stop_reason="not_worth_energy")
    assert outcome(early).endswith(
        "stopped because no move was expected to save frames worth its energy "
        "(policy.frame_value_J)"
    )
    odd = dataclasses.replace(hit, final_true_N=9.2, stop_reason="a_new_reason")
    assert outcome(odd) == "at the global minimum (true N 9.2); stopped because a new reason"


def test_the_energy_before_and_after_the_final_node_adds_up() -> None:
    """energy_used_J = energy_to_best_J + energy_after_best_J + final_observation_J, with the
    first visit of the final node read off the path by hand."""
    scenario, setup = _small()
    result = run_search(scenario, setup=setup)  # type: ignore[arg-type]
    first = [rec.index for rec in result.path].index(result.final_node)
    assert result.final_first_visit == first
    spent = sum(rec.move_energy_J for rec in result.path[: first + 1])
    assert result.energy_to_best_J == pytest.approx(spent, rel=1e-9, abs=1e-6)
    assert result.energy_after_best_J == pytest.approx(
        sum(rec.move_energy_J for rec in result.path[first + 1 :]), rel=1e-9, abs=1e-6
    )
    total = result.energy_to_best_J + result.energy_after_best_J + result.final_observation_J
    assert total == pytest.approx(result.energy_used_J, rel=1e-12)
    d = result.to_dict()
    assert (d["final_first_visit"], d["energy_to_best_J"], d["energy_after_best_J"]) == (
        first,
        result.energy_to_best_J,
        result.energy_after_best_J,
    )
