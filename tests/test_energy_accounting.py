"""What the budget is debited with: the shared DC bus, the gears, standing still, the presets."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from etsearch import ScenarioError, load_scenario, scenario_path
from etsearch.assets import load_pinocchio_arm
from etsearch.config.scenario import parse_scenario
from etsearch.dynamics.energy import EnergyModel, EnergySettings
from etsearch.dynamics.motor_power import gear_torque
from etsearch.robot.motors import DC_EQUIVALENT_VOLTAGE, irb4600
from etsearch.search.loop import run_search, setup_search

Q_HOME = np.array([0.0, 0.35, -0.8, 0.0, 1.6, 1.57])


def _moves(rng: np.random.Generator, m: int, spread: float = 0.5) -> tuple[np.ndarray, ...]:
    qa = Q_HOME + rng.uniform(-spread, spread, (m, 6))
    qb = Q_HOME + rng.uniform(-spread, spread, (m, 6))
    return qa, qb


def _model(**settings: object) -> EnergyModel:
    return EnergyModel(EnergySettings(**settings))


def test_a_shared_bus_move_costs_between_the_potential_energy_and_the_per_axis_cost(rng) -> None:
    # One DC link: the braking axes feed the driving ones. The move still pays at least the
    # potential energy it adds (Pinocchio's, independent of the power integral) and never more
    # than the drives would draw each on its own.
    shared = _model(bus="shared", standstill=False)
    per_axis = _model(bus="per_axis", standstill=False)
    arm = load_pinocchio_arm("camera")
    data = arm.createData()
    qa, qb = _moves(rng, 24)
    e_shared = shared.energies(qa, qb).energy_J
    e_axis = per_axis.energies(qa, qb).energy_J
    dpe = np.array(
        [
            pin.computePotentialEnergy(arm, data, b) - pin.computePotentialEnergy(arm, data, a)
            for a, b in zip(qa, qb, strict=True)
        ]
    )
    assert np.all(e_shared >= np.maximum(dpe, 0.0) - 1e-6)
    assert np.all(e_shared <= e_axis + 1e-9)
    assert np.any(e_shared < 0.95 * e_axis)  # the bus matters on some of these moves


def test_the_breakdown_adds_up_under_every_accounting(rng) -> None:
    qa, qb = _moves(rng, 3)
    for settings in ({}, {"bus": "per_axis"}, {"accounting": "paper"}, {"regeneration": True}):
        model = _model(**settings)
        for a, b in zip(qa, qb, strict=True):
            move = model.move(a, b)
            total = sum(move.breakdown_J.values())
            assert total == pytest.approx(move.energy_J, rel=1e-3), settings
            assert move.breakdown_J["gear_loss"] >= 0.0
            assert move.breakdown_J["braking"] >= 0.0


def test_gear_losses_cost_energy_and_vanish_with_an_ideal_gear(rng) -> None:
    qa, qb = _moves(rng, 6)
    lossy = _model(standstill=False).energies(qa, qb).energy_J
    ideal = _model(standstill=False, gear_losses=False).energies(qa, qb).energy_J
    assert np.all(lossy > ideal)
    perfect = EnergyModel(
        EnergySettings(standstill=False), motors=irb4600().with_overrides(eta=1.0)
    )
    assert perfect.energies(qa, qb).energy_J == pytest.approx(ideal, rel=1e-12)
    assert perfect.move(qa[0], qb[0]).breakdown_J["gear_loss"] == 0.0
    assert _model().move(qa[0], qb[0]).breakdown_J["gear_loss"] > 0.0


def test_the_gear_torque_follows_the_power_direction() -> None:
    m = irb4600()
    u = np.full(6, 100.0)
    fast = np.full(6, 50.0)  # motor speed, well above the smoothing speed
    driving = gear_torque(m, fast, u)
    back_driven = gear_torque(m, -fast, u)
    at_rest = gear_torque(m, np.zeros(6), u)
    assert driving == pytest.approx(u / (m.r * m.eta), rel=1e-6)
    assert back_driven == pytest.approx(u * m.eta / m.r, rel=1e-6)
    assert at_rest == pytest.approx(u / m.r, rel=1e-12)
    assert gear_torque(m, fast, u, losses=False) == pytest.approx(u / m.r, rel=1e-12)


def test_the_voltage_limit_is_the_dc_equivalent_one() -> None:
    m = irb4600()
    assert m.V_limit == pytest.approx(math.sqrt(1.5) * m.V_bus)
    assert abs(DC_EQUIVALENT_VOLTAGE - 1.2247) < 1e-4


def test_standing_still_costs_the_holding_power_for_the_settle_time_and_a_frame() -> None:
    model = _model()
    q = np.stack([Q_HOME, Q_HOME + 0.2])
    g = model.gravity_torques(q)
    m = model.motors
    copper = (m.R * (g / (m.r * m.K_m)) ** 2).sum(axis=1)
    hold = model.holding_power(q)
    assert hold == pytest.approx(copper + m.P_idle.sum(), rel=1e-12)
    assert m.P_idle.sum() == pytest.approx(180.0)
    on = model.energies(q[0], q[1:])
    off = _model(standstill=False).energies(q[0], q[1:])
    arrival = hold[1] * (model.settings.settle_s + 1.0 / 30.0)
    assert on.standstill_J[0] == pytest.approx(arrival, rel=1e-12)
    assert on.standby_J[0] == pytest.approx(m.P_idle.sum() * on.duration_s[0], rel=1e-12)
    assert on.energy_J[0] == pytest.approx(off.energy_J[0] + arrival + on.standby_J[0])
    assert on.drive_J[0] == pytest.approx(off.energy_J[0], rel=1e-12)
    assert _model(standstill=False).holding_power(q) == pytest.approx([0.0, 0.0])
    assert model.energies(q[0], q[:1]).energy_J[0] == 0.0  # staying put costs nothing


def test_the_paper_accounting_fixes_its_fields_and_refuses_contrary_ones() -> None:
    paper = EnergySettings(accounting="paper")
    assert (paper.bus, paper.gear_losses, paper.standstill) == ("per_axis", False, False)
    with pytest.raises(ScenarioError, match="contradicts accounting 'paper'"):
        EnergySettings(accounting="paper", bus="shared")
    with pytest.raises(ScenarioError, match=r"energy.*standstill"):
        parse_scenario({"name": "x", "energy": {"accounting": "paper", "standstill": True}})


def test_a_frame_rate_the_camera_cannot_give_is_refused() -> None:
    two_k = {"name": "x", "robot": {"resolution": [2208, 1242]}}
    assert parse_scenario(two_k).energy_settings().frame_rate_hz == 15.0
    with pytest.raises(
        ScenarioError, match=r"energy.frame_rate_hz = 30.0: the Zed 2 gives at most 15"
    ):
        parse_scenario(two_k | {"energy": {"frame_rate_hz": 30.0}})


@pytest.fixture(scope="module")
def paper_setup():
    scenario = load_scenario(scenario_path("paper"), ["seed=3"])
    return scenario, setup_search(scenario)


def test_the_final_observation_grows_with_n(paper_setup) -> None:
    _, setup = paper_setup
    node = 5
    costs = [setup.observation_J(node, n) for n in (0.5, 1.0, 1.2, 2.0, 7.3, 40.0)]
    assert costs[0] == costs[1]  # at least one frame
    assert costs[1] < costs[2] == costs[3] < costs[4] < costs[5]
    frame = 1.0 / 30.0
    assert costs[4] == pytest.approx(setup.holding_W[node] * 8 * frame, rel=1e-12)


def test_the_budget_is_debited_with_the_moves_and_the_final_observation(paper_setup) -> None:
    scenario, setup = paper_setup
    result = run_search(scenario, setup=setup)
    moves = sum(p.move_energy_J for p in result.path)
    final = setup.observation_J(result.final_node, result.final_N)
    assert result.final_observation_J == pytest.approx(final, rel=1e-12)
    assert result.final_observation_J > 0.0
    assert result.energy_used_J == pytest.approx(moves + final, rel=1e-9)
    assert result.standstill_J == pytest.approx(sum(p.standstill_J for p in result.path))
    assert 0.0 < result.standstill_J < moves
    assert result.energy_used_J <= result.energy_budget_J  # the observation was kept back
    assert result.final_frames == math.ceil(result.final_N - 1e-9)


@pytest.mark.slow
def test_a_stranded_run_takes_the_final_frames_its_energy_pays() -> None:
    # E_T = 0: the search spends to the end and ends away from its best node, where the frames
    # to take are more than the reserve kept back at the best node; it takes what is left.
    setup = None
    for seed, short in ((1, True), (3, False)):  # seed 1 ends short of 8 frames, seed 3 not
        scenario = load_scenario(
            scenario_path("paper_fig22"), [f"seed={seed}", "energy.e_threshold=0"]
        )
        setup = setup or setup_search(scenario)
        result = run_search(scenario, setup=setup)
        needed = math.ceil(result.final_N - 1e-9)
        assert result.energy_used_J <= result.energy_budget_J + 1e-9
        assert 0 <= result.final_frames <= needed
        assert (result.final_frames < needed) == short
        assert result.final_observation_J == pytest.approx(
            result.final_frames * setup.frame_J(result.final_node)
        )
    paper = run_search(
        load_scenario(
            scenario_path("paper"),
            ["seed=3", "energy.accounting=paper", "space.grid_resolution=0.05"],
        )
    )
    assert paper.final_observation_J == 0.0 and paper.standstill_J == 0.0
