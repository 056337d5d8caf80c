"""Measured precision of observation at a node (``etsearch precision``).

The paper assumes that averaging N = (σ / σ_target)² frames gives the precision it wants. Here
the camera arm is put at a node, both eyes are rendered once, and for each N ``repeats``
independent captures of N averaged frames (one exposure per eye, as a camera holds its
exposure while averaging) are taken; in each the marker is detected in both eyes
(:mod:`etsearch.vision.marker`) and triangulated (:mod:`etsearch.vision.stereo`). The spread of
those estimates is the precision that averaging buys:

* ``centre_spread_px``: per eye, √(var u + var v) of the detected centre, in [px];
* ``precision_m``: √(trace of the covariance) of the triangulated positions, in [m] (the 3D RMS
  distance from their mean);
* ``depth_spread_m``: their standard deviation along the left eye's optical axis, in [m], and
  the first-order prediction from the rig's depth resolution z² / (f · b) times the spread of
  the disparity.

The captures are those of :class:`etsearch.sim.precision.MarkerPrecision` (only the detector's
search window is corrupted; the exposure is the one chosen on the whole rendered frame).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.config.scenario import Scenario
from etsearch.errors import ArgumentError
from etsearch.robot.space import camera_configurations
from etsearch.sim.frames import EYES, FrameTaker, frames_needed, render_cell
from etsearch.sim.observe import MarkerObserver
from etsearch.sim.precision import MarkerPrecision, PrecisionPoint

__all__ = ["PrecisionPoint", "PrecisionResult", "loglog_slope", "precision_at_node"]

FloatArray = NDArray[np.float64]


def loglog_slope(x: ArrayLike, y: ArrayLike) -> float:
    """Least-squares slope of log y against log x (−1/2 for a spread that falls as 1 / √N).

    Raises:
        ArgumentError: Fewer than two points, or a value that is not positive.
    """
    xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if xs.shape != ys.shape or xs.size < 2:
        raise ArgumentError(f"a log-log slope needs two or more (x, y) pairs; got {xs.size}")
    if not (np.all(xs > 0.0) and np.all(ys > 0.0)):
        raise ArgumentError("a log-log slope needs positive x and y")
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


@dataclass(frozen=True)
class PrecisionResult:
    """Measured precision at one node.

    Attributes:
        node: Realistic node index.
        position: The node, (x, y, z) in [m].
        observable: Whether the marker is observable in the clean (noise-free) frames.
        reason: Why not ("" when observable).
        depth_m: The marker's depth along the left eye's axis, in [m].
        depth_resolution_m_per_px: z² / (f_px · b), in [m/px].
        marker_area_px: The disk's area in the clean left frame, in [px].
        error_clean_m: The clean frames' triangulation error, in [m] (rendering, occlusion).
        sigma_true: Expected σ of one frame per eye, in [DN] (0–255 scale).
        sigma_target: The scenario's σ_target, in [DN].
        N_sigma: ⌈(σ_true / σ_target)²⌉ (RMS over the eyes), the paper's N.
        repeats: Captures per N.
        points: One entry per N.
        slope_precision: Log–log slope of ``precision_m`` against N (−1/2 ideally).
        slope_centre: Log–log slope of the left eye's ``centre_spread_px`` against N.
    """

    node: int
    position: tuple[float, float, float]
    observable: bool
    reason: str
    depth_m: float
    depth_resolution_m_per_px: float
    marker_area_px: int
    error_clean_m: float
    sigma_true: dict[str, float]
    sigma_target: float
    N_sigma: int
    repeats: int
    points: tuple[PrecisionPoint, ...] = field(default_factory=tuple)
    slope_precision: float = math.nan
    slope_centre: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view (NaN as None)."""
        out: dict[str, Any] = _json(asdict(self))
        return out


def _json(value: Any) -> Any:
    if isinstance(value, float):
        return None if math.isnan(value) else value
    if isinstance(value, dict):
        return {k: _json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json(v) for v in value]
    return value


def precision_at_node(
    scenario: Scenario,
    node: int = 0,
    ns: Sequence[int] = (1, 4, 16, 64),
    *,
    repeats: int = 20,
    progress: Callable[[int, int], None] | None = None,
) -> PrecisionResult:
    """Measure the spread of the marker's image centre and 3D position at a node, per N.

    Args:
        scenario: The scenario (its seed seeds the noise).
        node: Realistic node index.
        ns: Frames averaged per capture, each ≥ 1.
        repeats: Independent captures per N, ≥ 2.
        progress: Called as ``progress(captures_done, captures_total)``.

    Returns:
        The result; ``observable`` False (and no points) when the clean frames do not show the
        marker in both eyes.

    Raises:
        ArgumentError: Bad node, frame count or number of repeats.
    """
    ns = [int(n) for n in ns]
    if not ns or min(ns) < 1:
        raise ArgumentError(f"frame counts must be >= 1; got {ns}")
    if repeats < 2:
        raise ArgumentError(f"repeats is {repeats}; a spread needs at least 2")
    positions = scenario.nodes().realistic_positions
    if not 0 <= node < positions.shape[0]:
        raise ArgumentError(
            f"node {node} does not exist; the scenario has {positions.shape[0]} realistic nodes "
            f"(0 to {positions.shape[0] - 1})"
        )
    q = camera_configurations(positions[node : node + 1], camera=scenario.camera())[0]
    field_ = None
    if scenario.noise.source == "field":
        from etsearch.search.loop import scenario_field

        field_ = scenario_field(scenario)
    cell = render_cell(scenario)
    data = mujoco.MjData(cell.model)
    cell.reset(data, q)
    taker = FrameTaker(scenario, cell.model, field_)
    observer = MarkerObserver(cell.model, scenario.camera())
    rng = np.random.default_rng(np.random.SeedSequence([scenario.seed, node, 20]))
    points: list[PrecisionPoint] = []
    try:
        meter = MarkerPrecision(taker, observer, data)
        sigma_true: dict[str, float] = {}
        for eye in EYES:
            exp = meter.exposures[eye]
            if taker.sensor is not None and exp is not None:
                sigma_true[eye] = taker.sensor.sigma_true(meter.clean[eye], exp, taker.channel)
            else:
                sigma_true[eye] = taker._field_sigma(meter.position)
        base = meter.base
        if base.observable:
            total = repeats * sum(ns)
            done = 0
            for n in ns:
                points.append(meter.measure(n, repeats, rng)[0])
                done += repeats * n
                if progress is not None:
                    progress(done, total)
    finally:
        taker.close()
    rms = math.sqrt(sum(s * s for s in sigma_true.values()) / len(sigma_true))
    good = [p for p in points if p.precision_m > 0.0 and p.centre_spread_px["left"] > 0.0]
    slope_p = slope_c = math.nan
    if len(good) > 1:
        slope_p = loglog_slope([g.n for g in good], [g.precision_m for g in good])
        slope_c = loglog_slope([g.n for g in good], [g.centre_spread_px["left"] for g in good])
    p = positions[node]
    return PrecisionResult(
        node=int(node),
        position=(float(p[0]), float(p[1]), float(p[2])),
        observable=base.observable,
        reason=base.reason,
        depth_m=base.depth_m,
        depth_resolution_m_per_px=meter.depth_resolution,
        marker_area_px=int(base.detections["left"].area_px),
        error_clean_m=base.error_m,
        sigma_true=sigma_true,
        sigma_target=scenario.noise.sigma_target,
        N_sigma=frames_needed(rms, scenario.noise.sigma_target),
        repeats=int(repeats),
        points=tuple(points),
        slope_precision=slope_p,
        slope_centre=slope_c,
    )
