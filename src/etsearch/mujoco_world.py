"""The MuJoCo world: every move of the search is simulated, and its measured energy is debited.

Same interface as :class:`etsearch.world.AnalyticWorld`. The policy still plans with the energy
model (its rows); the world moves the simulated arm with the paper's controller
(:mod:`etsearch.sim`) and reports the energy the simulated motors drew. N still comes from the
scenario's noise field, evaluated where the simulated camera's optical centre actually is (the
frames issue replaces this with rendered frames).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from etsearch.assets import load_pinocchio_arm
from etsearch.cell import build_cell
from etsearch.fields import NoiseField
from etsearch.rows import EnergyRows
from etsearch.scenario import Scenario
from etsearch.sim import CellSimulator

__all__ = ["MujocoWorld"]

FloatArray = NDArray[np.float64]


class MujocoWorld:
    """A search world backed by the MuJoCo cell.

    Args:
        scenario: The scenario (scene, simulation, energy and noise sections).
        positions: Node positions, shape (n, 3), in [m].
        configurations: Node configurations, shape (n, 6), in [rad].
        rows: The energy model's rows (the planned cost of each move).
        field: The noise field σ(p).
    """

    def __init__(
        self,
        scenario: Scenario,
        positions: FloatArray,
        configurations: FloatArray,
        rows: EnergyRows,
        field: NoiseField,
    ) -> None:
        self.positions = positions
        self.configurations = configurations
        self.rows = rows
        self.field = field
        self.sigma_target = scenario.noise.sigma_target
        self.estimator_noise = scenario.noise.estimator_noise
        sim_cfg, scene, energy = scenario.simulation, scenario.scene, scenario.energy
        motors = energy.motors.parameters()
        balanced = energy.gravity == "balanced"
        self.cell = build_cell(
            scenario.geometry(),
            motors,
            resolution=scenario.robot.resolution,
            light_rig=scene.light_rig,
            light_scale=scene.light_scale,
            headlight=scene.headlight,
            motor_torque_limit=sim_cfg.motor_torque_limit_Nm,
            gravity_balanced=balanced,
            payload_kg=sim_cfg.mismatch.payload_kg,
            friction_Nm=sim_cfg.mismatch.friction_Nm,
            timestep=sim_cfg.timestep,
        )
        self.sim = CellSimulator(
            self.cell,
            load_pinocchio_arm("camera"),
            motors,
            tau_in=energy.tau_in,
            settling_band=energy.settling_band,
            regeneration=energy.regeneration,
            hold_s=sim_cfg.hold_s,
            timeout_s=sim_cfg.timeout_s,
            gravity_balanced=balanced,
        )
        self.last_move: dict[str, Any] | None = None
        self.moves: list[dict[str, Any]] = []

    def begin(self, node: int) -> None:
        """Put the simulated arm at rest at ``node``."""
        self.sim.reset(self.configurations[node])

    def measure(self, node: int, rng: np.random.Generator) -> float:
        """N from one frame where the simulated camera is (near ``node``)."""
        del node
        sigma = float(self.field.sigma(self.sim.optical_centre()[None, :])[0])
        if self.estimator_noise > 0.0:
            sigma *= max(1.0 + self.estimator_noise * rng.standard_normal(), 1e-3)
        return (sigma / self.sigma_target) ** 2

    def move(self, source: int, target: int) -> float:
        """Simulate the move; returns the measured energy, in [J]."""
        model = self.rows.model
        planned = model.energies(self.configurations[source], self.configurations[target])
        tau = float(planned.tau_delay_s[0])
        result = self.sim.move(self.configurations[target], tau)
        energy_model = float(self.rows.row(source)[target])
        info = {
            "energy_model_J": energy_model,
            "energy_measured_J": result.energy_measured_J,
            "energy_ratio": result.energy_measured_J / energy_model if energy_model > 0 else 1.0,
            "settling_s": result.settling_s,
            "settled": result.settled,
            "tracking_error_rad": result.tracking_error_rad,
            "tau_delay_s": tau,
            "saturated": result.saturated,
            "dwell_s": result.dwell_s,
            "dwell_energy_J": result.dwell_energy_J,
        }
        self.last_move = info
        self.moves.append(info)
        return result.energy_measured_J
