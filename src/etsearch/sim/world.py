"""The MuJoCo world: every move is simulated, every node is measured from rendered frames.

Same interface as :class:`etsearch.search.world.AnalyticWorld`. The policy still plans with the
energy model (its rows); the world moves the simulated arm, a plant with its own parameters
(``simulation.mismatch``), with the paper's controller on the nominal model
(:mod:`etsearch.sim.moves`, :mod:`etsearch.sim.plant`) and reports the energy its simulated
drives drew. At each visited node
it renders both eyes of the stereo camera where the simulated camera actually is, corrupts them
(the sensor model, or the analytic field's σ; see :mod:`etsearch.sim.frames`), estimates σ̂ with the
scenario's estimator and returns N = ⌈(σ̂ / σ_target)²⌉. ``noise.estimator_noise`` does not apply
here: the estimator's own error is the measurement noise.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray

from etsearch.config.scenario import MismatchConfig, Scenario
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.robot.arms import load_arm_pinocchio
from etsearch.robot.motors import MotorParameters
from etsearch.search.world import MeasuredMove, Measurement, MoveOutcome
from etsearch.sim.cell import Cell, build_cell
from etsearch.sim.frames import FrameTaker
from etsearch.sim.moves import CellSimulator
from etsearch.sim.plant import plant_motors
from etsearch.vision.fields import NoiseField

__all__ = ["MujocoWorld"]

FloatArray = NDArray[np.float64]


def build_simulator(
    scenario: Scenario,
    mismatch: MismatchConfig,
    *,
    resolution: tuple[int, int],
    trajectory_hz: float = 50.0,
) -> tuple[MotorParameters, Cell, CellSimulator]:
    """The simulated camera arm of a scenario, with ``mismatch`` applied to the plant only.

    Args:
        scenario: Its energy, scene and simulation sections set the drives, the cell and the
            controller (which keeps the nominal motors).
        mismatch: How the plant differs from the nominal model.
        resolution: The cameras' (width, height), in [px].
        trajectory_hz: Rate of the joint log kept with each move, in [Hz] (0: none).

    Returns:
        The plant's drives, the compiled cell and the simulator.
    """
    sim_cfg, scene, energy = scenario.simulation, scenario.scene, scenario.energy
    nominal = scenario.motors()
    plant = plant_motors(
        nominal,
        friction_scale=mismatch.friction_scale,
        K_m_scale=mismatch.K_m_scale,
        R_scale=mismatch.R_scale,
    )
    balanced = energy.gravity == "balanced"
    cell = build_cell(
        scenario.cell_layout(),
        plant,
        resolution=resolution,
        light_rig=scene.light_rig,
        light_scale=scene.light_scale,
        headlight=scene.headlight,
        motor_torque_limit=sim_cfg.motor_torque_limit_Nm,
        gravity_balanced=balanced,
        payload_kg=mismatch.payload_kg,
        friction_Nm=mismatch.friction_Nm,
        link_mass_scale=mismatch.link_mass_scale,
        timestep=sim_cfg.timestep,
    )
    sim = CellSimulator(
        cell,
        load_arm_pinocchio(str(scenario.robot.model)),
        nominal,
        tau_in=energy.tau_in,
        settling_band=energy.settling_band,
        regeneration=energy.regeneration,
        hold_s=sim_cfg.hold_s,
        timeout_s=sim_cfg.timeout_s,
        gravity_balanced=balanced,
        trajectory_hz=trajectory_hz,
        plant=plant,
    )
    return plant, cell, sim


class MujocoWorld:
    """A search world backed by the MuJoCo cell.

    Args:
        scenario: The scenario (scene, simulation, energy and noise sections).
        positions: Node positions, shape (n, 3), in [m].
        configurations: Node configurations, shape (n, 6), in [rad].
        rows: The energy model's rows (the planned cost of each move).
        field: The noise field σ(p) (used when ``noise.source`` is ``field``).

    Attributes:
        sim: The simulator of the camera arm.
        frames: The camera (renders, corrupts and measures its frames).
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
        #: The drives as the plant has them (the mismatch applied to the nominal ones).
        self.plant, self.cell, self.sim = build_simulator(
            scenario, scenario.simulation.mismatch, resolution=scenario.robot.resolution
        )
        self.frames = FrameTaker(
            scenario, self.cell.model, field if scenario.noise.source == "field" else None
        )
        self._moves: list[MeasuredMove] = []
        self._measurements: list[Measurement] = []

    @property
    def moves(self) -> Sequence[MeasuredMove]:
        """The figures of every simulated move so far, in order."""
        return self._moves

    @property
    def measurements(self) -> Sequence[Measurement]:
        """Every measurement so far, in order (with its frames and their summary)."""
        return self._measurements

    def close(self) -> None:
        """Free the renderer."""
        self.frames.close()

    def begin(self, node: int) -> None:
        """Put the simulated arm at rest at ``node``."""
        self.sim.reset(self.configurations[node])

    def measure(self, node: int, rng: np.random.Generator) -> Measurement:
        """N from the frames the camera takes where the simulated arm is (near ``node``)."""
        mujoco.mj_forward(self.sim.model, self.sim.data)
        frames = self.frames.measure(self.sim.data, rng, node)
        measurement = Measurement(
            node=node,
            N=frames.N,
            sigma_estimate=float(frames.sigma_estimate),
            sigma_true=float(frames.sigma_true),
            frames=frames,
            summary=frames.summary(),
        )
        self._measurements.append(measurement)
        return measurement

    def move(self, source: int, target: int) -> MoveOutcome:
        """Simulate the move; the measured energy is the one debited, in [J]."""
        model = self.rows.model
        planned = model.energies(self.configurations[source], self.configurations[target])
        scale = float(planned.scale_s[0])
        if model.smooth:
            smooth = model.profile(scale).smooth if scale > 0.0 else None
            tau = 0.0
            result = self.sim.move(self.configurations[target], smooth=smooth)
        else:
            tau = scale
            result = self.sim.move(self.configurations[target], tau)
        energy_model = float(self.rows.row(source)[target])
        measured = MeasuredMove(
            energy_model_J=energy_model,
            energy_measured_J=result.energy_measured_J,
            energy_ratio=result.energy_measured_J / energy_model if energy_model > 0 else 1.0,
            settling_s=result.settling_s,
            settled=result.settled,
            tracking_error_rad=result.tracking_error_rad,
            tau_delay_s=tau,
            saturated=result.saturated,
            dwell_s=result.dwell_s,
            dwell_energy_J=result.dwell_energy_J,
            sim_time_s=result.sim_time_s,
            trajectory_t=result.trajectory_t,
            trajectory_q=result.trajectory_q,
            peak_current_A=result.peak_current_A,
            saturated_s=result.saturated_s,
            per_joint_J=result.per_joint_J,
        )
        self._moves.append(measured)
        return MoveOutcome(energy_J=result.energy_measured_J, measured=measured)
