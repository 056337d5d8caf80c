"""Worlds: what the camera sees and what a move costs.

A :class:`World` answers two questions for the search loop: "the camera is at node i: what N
does one frame give?" (a :class:`Measurement`) and "what did the move from i to j cost?" (a
:class:`MoveOutcome`). The analytic world answers the first from a noise field and the second
from the energy model. The MuJoCo world (:class:`etsearch.sim.world.MujocoWorld`) answers both
from simulation, behind the same interface, and fills in the optional figures of both results.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import NRule
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.search.observation import FinalObservation, FrameSummary
from etsearch.vision.fields import NoiseField
from etsearch.vision.frame_count import frames_for

__all__ = ["AnalyticWorld", "Frames", "MeasuredMove", "Measurement", "MoveOutcome", "World"]

FloatArray = NDArray[np.float64]


class Frames(Protocol):
    """What a rendering world's camera saw at a node (:class:`etsearch.sim.frames.NodeFrames`)."""

    @property
    def node(self) -> int:
        """Node index."""
        ...

    @property
    def clean(self) -> Mapping[str, NDArray[np.uint8]]:
        """Rendered frames per eye (``"left"``, ``"right"``), uint8 RGB (H, W, 3)."""
        ...

    @property
    def noisy(self) -> Mapping[str, NDArray[np.uint8]]:
        """The frames out of the sensor per eye, uint8 RGB (H, W, 3)."""
        ...

    @property
    def sigma_estimate(self) -> float:
        """σ̂ of the measured eye(s), in [DN] on the 0–255 scale."""
        ...

    @property
    def sigma_true(self) -> float:
        """The noise model's expected σ there, in [DN]."""
        ...


@dataclass(frozen=True)
class Measurement:
    """What one measurement at a node gave.

    Attributes:
        node: The node measured (index into the realistic nodes).
        N: N = (σ̂ / σ_target)² (rendered worlds: ⌈(σ̂ / σ_target)²⌉), the frames to average.
        sigma_estimate: The estimator's σ̂ of the frame(s), in [DN] on the 0–255 scale
            (rendered worlds); None where no frame is rendered.
        sigma_true: The noise model's expected σ of those frames, same units; None likewise.
        frames: The frames themselves, where a consumer asked the rendering world to keep
            them (:meth:`etsearch.sim.world.MujocoWorld.keep_frames`), else None: the pixel
            arrays are dropped once the summary is computed.
        summary: The numbers of the frames (the ``frames`` entries of ``result.json``), else
            None.
        fit: Whether the node may be the final node (False where the marker is not
            observable, ``noise.final_needs_marker``); its N informs the search either way.
    """

    node: int
    N: float
    sigma_estimate: float | None = None
    sigma_true: float | None = None
    frames: Frames | None = None
    summary: FrameSummary | None = None
    fit: bool = True


@dataclass(frozen=True)
class MeasuredMove:
    """What a simulated move measured on the way (the MuJoCo world's figures).

    Attributes:
        energy_model_J: The energy model's price of the move, in [J].
        energy_measured_J: Energy the simulated motors drew up to settling, in [J].
        energy_ratio: ``energy_measured_J / energy_model_J`` (1 for a move the model prices at
            0).
        settling_s: Simulated settling time, in [s] (the timeout if it did not settle).
        settled: Whether the move settled before the timeout.
        tracking_error_rad: Largest deviation from the designed response, in [rad].
        tau_delay_s: τ_delay of the reference the move followed, in [s].
        saturated: Fraction of physics steps with an actuator at its torque limit.
        dwell_s: Simulated time after settling until the arm was at rest, in [s].
        dwell_energy_J: Energy drawn during that dwell, in [J] (not debited).
        sim_time_s: Simulated time of the move, dwell included, in [s].
        trajectory_t: Times of the decimated joint log, shape (k,), in [s] since the move began.
        trajectory_q: Camera-arm joint angles at those times, shape (k, n_joints), in [rad].
        peak_current_A: Largest |i| of each joint's winding over the move, shape (6,), in [A].
        saturated_s: Time with a drive at its current or voltage limit, in [s].
        per_joint_J: Measured energy of each joint's drive, shape (6,), in [J].
    """

    energy_model_J: float
    energy_measured_J: float
    energy_ratio: float
    settling_s: float
    settled: bool
    tracking_error_rad: float
    tau_delay_s: float
    saturated: float
    dwell_s: float
    dwell_energy_J: float
    sim_time_s: float
    trajectory_t: FloatArray
    trajectory_q: FloatArray
    peak_current_A: FloatArray = field(default_factory=lambda: np.zeros(6))
    saturated_s: float = 0.0
    per_joint_J: FloatArray = field(default_factory=lambda: np.zeros(6))


@dataclass(frozen=True)
class MoveOutcome:
    """What one move of the camera cost.

    Attributes:
        energy_J: The energy debited from the budget for the move, in [J]: the model's in the
            analytic world, the measured one in a simulated world (with the model's standby
            and standstill terms, which the plant does not simulate).
        measured: What the simulated move measured; None when the move was not simulated.
    """

    energy_J: float
    measured: MeasuredMove | None = None


class World(Protocol):
    """The environment of a search over a fixed node set.

    Attributes:
        positions: Node positions, shape (n, 3), in [m].
    """

    positions: FloatArray

    @property
    def moves(self) -> Sequence[MeasuredMove]:
        """The figures of every simulated move so far, in order (empty if it simulates none)."""
        ...

    @property
    def measurements(self) -> Sequence[Measurement]:
        """The measurements from rendered frames so far, in order (empty if it renders none)."""
        ...

    def begin(self, node: int) -> None:
        """Put the camera at its start node."""
        ...

    def measure(self, node: int, rng: np.random.Generator) -> Measurement:
        """Measure N = (σ̂ / σ_target)² from one frame at ``node``."""
        ...

    def move(self, source: int, target: int) -> MoveOutcome:
        """Move the camera from ``source`` to ``target``; what it cost (energy in [J])."""
        ...

    def keep_frames(self, count: int = 1) -> None:
        """Keep the pixels of the newest ``count`` measurements (a recording reads them).

        A rendering world drops a measurement's frames once its summary is computed
        (:meth:`etsearch.sim.world.MujocoWorld.keep_frames`); a world without frames ignores it.
        """
        ...

    def observe_final(self, node: int, n_frames: float) -> FinalObservation | None:
        """The marker at the final ``node`` after averaging its ``n_frames`` frames.

        A rendering world looks (:meth:`etsearch.sim.world.MujocoWorld.observe_final`); a world
        that renders nothing returns None.
        """
        ...

    def close(self) -> None:
        """Free what the world holds (a renderer); a world that holds nothing does nothing."""
        ...


@dataclass
class AnalyticWorld:
    """N from a noise field, energy from the model.

    Each frame's noise estimate is σ̂ = σ(p) · (1 + ε), ε ~ 𝒩(0, ``estimator_noise``²), the
    relative error of a single-image noise estimator; N = (σ̂ / σ_target)².

    Args:
        positions: Node positions, shape (n, 3), in [m].
        field: The noise field σ(p).
        sigma_target: σ_noise_reduced, in intensity units.
        rows: Energy rows over the same nodes (the cost of a move).
        estimator_noise: Relative standard deviation of σ̂, >= 0.
        whole_frames: Report N = ⌈(σ̂ / σ_target)²⌉, the frames a camera averages (as the
            rendered worlds do), instead of the paper's real-valued (σ̂ / σ_target)².
        floor: The sensor's spatial floor σ_floor per node, shape (n,), in the field's units;
            with it (and ``whole_frames``) N follows ``n_rule``
            (:func:`etsearch.vision.frame_count.frames_for`) and the field is a single frame's
            whole σ, temporal and fixed (a rendered truth map's).
        n_rule: ``floor`` or ``paper``.
        infeasible_N: N where σ_target ≤ σ_floor.
        view_factor: A factor on σ per node, shape (n,): a pose grid's view terms
            (:func:`etsearch.vision.view_terms.view_factor`); None: 1 everywhere.
    """

    positions: FloatArray
    field: NoiseField
    sigma_target: float
    rows: EnergyRows
    estimator_noise: float = 0.0
    whole_frames: bool = False
    floor: FloatArray | None = None
    n_rule: NRule = NRule.PAPER
    infeasible_N: float = 1.0e4
    view_factor: FloatArray | None = None

    def __post_init__(self) -> None:
        self.sigma = self.field.sigma(self.positions)
        if self.view_factor is not None:
            self.sigma = self.sigma * np.asarray(self.view_factor, dtype=float)
        self.true_n = (self.sigma / self.sigma_target) ** 2
        if self.whole_frames:
            self.true_n = np.array([self._count(k, s) for k, s in enumerate(self.sigma)])

    def _count(self, node: int, sigma: float) -> float:
        """The whole frames a single frame of σ needs at ``node``."""
        floor = 0.0 if self.floor is None else float(self.floor[node])
        return frames_for(sigma, self.sigma_target, floor, self.n_rule, self.infeasible_N).N

    @property
    def global_min_node(self) -> int:
        """The node with the smallest true N (lowest index on ties)."""
        return int(np.argmin(self.true_n))

    @property
    def moves(self) -> Sequence[MeasuredMove]:
        """Always empty: the analytic world simulates no move."""
        return ()

    @property
    def measurements(self) -> Sequence[Measurement]:
        """Always empty: the analytic world renders no frame."""
        return ()

    def begin(self, node: int) -> None:
        """Nothing to do: the analytic camera is wherever the search says."""
        del node

    def measure(self, node: int, rng: np.random.Generator) -> Measurement:
        """N from one frame at ``node``, with the estimator's noise (no frame, no σ̂ reported)."""
        sigma = self.sigma[node]
        if self.estimator_noise > 0.0:
            sigma = sigma * max(1.0 + self.estimator_noise * rng.standard_normal(), 1e-3)
        if self.whole_frames:
            return Measurement(node, self._count(node, float(sigma)))
        return Measurement(node, float((sigma / self.sigma_target) ** 2))

    def move(self, source: int, target: int) -> MoveOutcome:
        """The move at the model's price: energy debited = model energy, in [J]."""
        return MoveOutcome(energy_J=float(self.rows.row(source)[target]))

    def keep_frames(self, count: int = 1) -> None:
        """Nothing to keep: the analytic world renders no frame."""
        del count

    def observe_final(self, node: int, n_frames: float) -> None:
        """None: the analytic world renders no frame to observe the marker in."""
        del node, n_frames

    def close(self) -> None:
        """Nothing to free."""
