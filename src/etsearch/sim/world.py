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

Both eyes are rendered at every node, and the marker is observed in the noisy pair
(:mod:`etsearch.sim.observe`): the summary of every measurement has ``marker_detected``,
``marker_error_m`` and ``precision_m`` (the 3D spread of ``noise.precision_repeats`` independent
single-frame captures, :mod:`etsearch.sim.precision`). With ``noise.objective: precision`` the N
returned is ⌈(precision_m / precision_target_m)²⌉ instead (``noise.unobservable_N`` where the
marker is not observable). Under ``objective: sigma`` such a node keeps the paper's N from σ̂
unless ``noise.reject_unobservable`` is true (then it gets ``noise.unobservable_N`` too); with
``noise.final_needs_marker`` (the default) it is marked unfit (:attr:`Measurement.fit`), so the
search never ends there, while its N still informs the estimates. The eye that is not measured
is rendered only around the marker (:attr:`FrameTaker.window_eyes`).
:meth:`MujocoWorld.observe_final` averages the final node's N frames. These draws come from
streams of their own (seeded by the scenario's seed and the node), so they never change the
measurement stream: with ``objective: sigma`` a run at nodes where the marker is observable
decides as before.

The pixel arrays are not kept: once a measurement's summary is computed, :attr:`Measurement.frames`
is None in what :meth:`MujocoWorld.measure` returns and in :attr:`MujocoWorld.measurements` (a
1080p stereo pair is about 12 MB a node). A consumer that reads them (the Rerun recording) asks
with :meth:`MujocoWorld.keep_frames`: the newest measurements then keep theirs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from etsearch.choices import Gravity, NoiseSource, Objective
from etsearch.config.scenario import MismatchConfig, Scenario
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.errors import ArgumentError
from etsearch.robot.arms import load_arm_pinocchio
from etsearch.robot.motors import MotorParameters
from etsearch.search.observation import FinalObservation, FrameSummary
from etsearch.search.world import MeasuredMove, Measurement, MoveOutcome
from etsearch.sim.cell import Cell, build_cell
from etsearch.sim.frames import EYES, FrameTaker, Window, frames_needed, to_local
from etsearch.sim.moves import CellSimulator
from etsearch.sim.observe import MarkerObserver
from etsearch.sim.plant import plant_motors
from etsearch.sim.precision import MarkerPrecision
from etsearch.stages import stage
from etsearch.vision.exposure import saturated_fraction
from etsearch.vision.fields import NoiseField

__all__ = ["FINAL_FRAMES_CAP", "MujocoWorld"]

#: Most frames :meth:`MujocoWorld.observe_final` averages per capture (a larger N is capped).
FINAL_FRAMES_CAP = 4096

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
        J_m_scale=mismatch.J_m_scale,
    )
    balanced = energy.gravity == Gravity.BALANCED
    cell = build_cell(
        scenario.cell_layout(),
        plant,
        resolution=resolution,
        light_rig=scene.light_rig,
        light_scale=scene.light_scale,
        headlight=scene.headlight,
        headroom=scenario.render_headroom,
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
        bus=energy.bus,
        gear_losses=energy.gear_losses,
        hold_s=sim_cfg.hold_s,
        timeout_s=sim_cfg.timeout_s,
        gravity_balanced=balanced,
        trajectory_hz=trajectory_hz,
        plant=plant,
    )
    return plant, cell, sim


def _region(
    image: NDArray[np.uint8], window: Window | None, offset: tuple[int, int]
) -> float | None:
    """Saturated fraction of ``window`` (frame pixels) of an image at ``offset`` in the frame.

    ``offset`` is the image's top-left pixel (row, column) in the frame; None when the window is
    None or off the image.
    """
    if window is None:
        return None
    value = saturated_fraction(image, to_local(window, offset))
    return None if math.isnan(value) else value


class MujocoWorld:
    """A search world backed by the MuJoCo cell.

    Args:
        scenario: The scenario (scene, simulation, energy and noise sections).
        positions: Node positions, shape (n, 3), in [m].
        configurations: Node configurations, shape (n, n_joints), in [rad].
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
            scenario, self.cell.model, field if scenario.noise.source == NoiseSource.FIELD else None
        )
        # the marker is triangulated from both eyes: an eye that is not measured is rendered
        # only around the marker (each eye has its own noise stream, so this changes no σ̂)
        # (and so is a measured eye whose estimator reads it at a lower resolution)
        self.frames.window_eyes = tuple(
            e for e in EYES if e not in self.frames.eyes or self.frames.estimator_scale < 1.0
        )
        self.observer = MarkerObserver(self.cell.model, scenario.camera(), lenses=scenario.lenses())
        noise = scenario.noise
        self.objective = Objective(noise.objective)
        self.precision_target_m = float(noise.precision_target_m)
        self.precision_repeats = int(noise.precision_repeats)
        self.precision_whole_frames = bool(noise.precision_whole_frames)
        #: Whether every measurement takes the precision captures (a decision reads them only
        #: under ``objective: precision``; ``noise.node_precision`` asks for them anyway).
        self.node_precision = self.objective == Objective.PRECISION or bool(noise.node_precision)
        self.unobservable_N = float(noise.unobservable_N)
        self.reject_unobservable = bool(noise.reject_unobservable)
        self.final_needs_marker = bool(noise.final_needs_marker)
        self.seed = int(scenario.seed)
        self._moves: list[MeasuredMove] = []
        self._measurements: list[Measurement] = []
        self._frames_kept = 0

    @property
    def moves(self) -> Sequence[MeasuredMove]:
        """The figures of every simulated move so far, in order."""
        return self._moves

    @property
    def measurements(self) -> Sequence[Measurement]:
        """Every measurement so far, in order, with its summary.

        Only the newest :attr:`frames_kept` of them keep their frames; the others have
        ``frames`` None.
        """
        return self._measurements

    @property
    def frames_kept(self) -> int:
        """How many of the newest measurements keep their frames (0 by default)."""
        return self._frames_kept

    def keep_frames(self, count: int = 1) -> None:
        """Keep the frames of the newest ``count`` measurements from now on.

        A consumer that reads the frames after :meth:`measure` returns asks for them here (the
        Rerun recorder asks for 1: it logs the newest frames at every visit). Asking never
        lowers what another consumer asked for.

        Args:
            count: Measurements whose frames stay, >= 0.

        Raises:
            ArgumentError: ``count`` is negative.
        """
        if count < 0:
            raise ArgumentError(f"keep_frames count must be >= 0, got {count}")
        self._frames_kept = max(self._frames_kept, int(count))

    def _remember(self, measurement: Measurement) -> Measurement:
        """Add ``measurement`` to the history; drop frames beyond the newest kept ones."""
        if self._frames_kept == 0:
            measurement = replace(measurement, frames=None)
        self._measurements.append(measurement)
        old = len(self._measurements) - 1 - self._frames_kept
        if old >= 0 and self._measurements[old].frames is not None:
            self._measurements[old] = replace(self._measurements[old], frames=None)
        return measurement

    def close(self) -> None:
        """Free the renderer."""
        self.frames.close()

    def begin(self, node: int) -> None:
        """Put the simulated arm at rest at ``node``."""
        self.sim.reset(self.configurations[node])

    def snapshot(self) -> dict[str, object]:
        """The simulated arm's state now (:meth:`CellSimulator.snapshot`), for a checkpoint."""
        return self.sim.snapshot()

    def restore(self, snapshot: dict[str, object]) -> None:
        """Continue from a :meth:`snapshot` (a resumed run), exactly where it was taken."""
        self.sim.restore(snapshot)

    def _stream(self, node: int, purpose: int) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self.seed, int(node), purpose]))

    def measure(self, node: int, rng: np.random.Generator) -> Measurement:
        """N from the frames the camera takes where the simulated arm is (near ``node``)."""
        data = self.sim.data
        mujoco.mj_forward(self.sim.model, data)
        windows = self.observer.windows(data)
        frames = self.frames.measure(data, rng, node, windows)
        offsets = {eye: frames.offset(eye) for eye in frames.noisy}
        with stage("observe"):
            seen = self.observer.observe(data, frames.noisy, windows, offsets)
            detected: float | None = None
            precision = math.nan
            if self.node_precision:
                meter = MarkerPrecision(self.frames, self.observer, data, frames.clean, offsets)
                point, _ = meter.measure(1, self.precision_repeats, self._stream(node, 22))
                detected = point.detected
                precision = point.precision_m if seen.observable else math.nan
        n_precision: float | None = None
        if math.isfinite(precision) and precision > 0.0 and self.precision_whole_frames:
            n_precision = float(frames_needed(precision, self.precision_target_m))
        elif math.isfinite(precision) and precision > 0.0:
            n_precision = (precision / self.precision_target_m) ** 2
        elif self.node_precision:
            n_precision = self.unobservable_N
        if self.objective == Objective.PRECISION:
            n = self.unobservable_N if n_precision is None else n_precision
        elif not seen.observable and self.reject_unobservable:
            n = self.unobservable_N  # the marker cannot be found here: not a valid final node
        else:
            n = frames.N
        summary = frames.to_dict() | seen.to_dict()
        summary["saturated_fraction"] = {
            eye: {
                "frame": _region(img, frames.regions.get(eye), frames.offset(eye)),
                "marker_region": _region(img, seen.windows.get(eye), frames.offset(eye)),
                "rendered": list(frames.regions[eye]) if eye in frames.regions else None,
            }
            for eye, img in frames.noisy.items()
        }
        summary |= {
            "precision_m": None if math.isnan(precision) else precision,
            "precision_detected": detected,
            "N_sigma": frames.N,
            "N_precision": n_precision,
            "objective": self.objective,
        }
        measurement = Measurement(
            node=node,
            N=n,
            sigma_estimate=float(frames.sigma_estimate),
            sigma_true=float(frames.sigma_true),
            frames=frames,
            summary=FrameSummary.from_dict(summary),
            fit=bool(seen.observable) or not self.final_needs_marker,
        )
        return self._remember(measurement)

    def observe_final(self, node: int, n_frames: float) -> FinalObservation:
        """The marker at the final node after averaging its N frames (``final_observation``).

        One capture of N averaged frames per eye gives ``marker_detected`` and
        ``marker_error_m``; ``noise.precision_repeats`` independent such captures give
        ``precision_m``. N is capped at :data:`FINAL_FRAMES_CAP`.

        Args:
            node: The final node (the camera is where the simulated arm stopped).
            n_frames: Its N.

        Returns:
            ``node``, ``frames_averaged``, ``marker_detected``, ``marker_error_m``,
            ``precision_m``, ``marker_position``, ``marker_truth``, ``marker_reason``, ...
        """
        data = self.sim.data
        mujoco.mj_forward(self.sim.model, data)
        n = int(min(max(math.ceil(float(n_frames) - 1e-9), 1), FINAL_FRAMES_CAP))
        with stage("observe"):
            meter = MarkerPrecision(self.frames, self.observer, data)
            rng = self._stream(node, 23)
            averaged = meter.capture(n, rng)
            point, _ = meter.measure(n, self.precision_repeats, rng)
        precision = point.precision_m if averaged.observable else math.nan
        summary = averaged.to_dict()
        return FinalObservation(
            node=int(node),
            frames_averaged=n,
            marker_detected=summary["marker_detected"],
            marker_error_m=summary["marker_error_m"],
            precision_m=None if math.isnan(precision) else precision,
            precision_detected=point.detected,
            marker_position=summary["marker_position"],
            marker_truth=summary["marker_truth"],
            marker_reason=summary["marker_reason"],
            objective=self.objective,
            precision_target_m=self.precision_target_m,
        )

    def move(self, source: int, target: int) -> MoveOutcome:
        """Simulate the move; the measured energy is the one debited, in [J].

        Debited: the drives' measured ∫ v·i over the move, plus the model's price of the drives'
        standby and brake power over it and of standing still at its end
        (:attr:`etsearch.dynamics.energy.EnergyBatch.standby_J`, ``standstill_J``; 0 unless
        ``energy.standstill``), which the plant does not simulate. ``energy_model_J`` of the
        record is the model's price of the drives' part alone, what the measurement is
        compared with.
        """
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
        extra = float(planned.standby_J[0] + planned.standstill_J[0])
        energy_model = float(self.rows.row(source)[target]) - extra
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
        return MoveOutcome(energy_J=result.energy_measured_J + extra, measured=measured)
