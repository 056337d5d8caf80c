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

Noise is independent from pixel to pixel, so only a window around the marker (the detector's
search window) is corrupted for each capture; the exposure is the one the auto-exposure chose on
the whole rendered frame.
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
from etsearch.sim.frames import EYES, FrameTaker, render_cell
from etsearch.sim.observe import MarkerObserver
from etsearch.vision.sensor import CHANNELS, Exposure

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
class PrecisionPoint:
    """What ``repeats`` captures of N averaged frames gave.

    Attributes:
        n: Frames averaged per capture.
        detected: Fraction of the captures in which the marker was observable.
        centre_spread_px: Per eye, √(var u + var v) of the detected centre, in [px].
        precision_m: √(trace cov) of the triangulated positions, in [m] (NaN below 2).
        depth_spread_m: Their standard deviation along the optical axis, in [m].
        depth_predicted_m: z² / (f · b) · std(disparity), the rig's first-order figure, in [m].
        marker_error_m: Mean ‖position − truth‖ over the captures, in [m].
        bias_m: ‖mean position − truth‖, in [m] (what averaging cannot remove).
    """

    n: int
    detected: float
    centre_spread_px: dict[str, float]
    precision_m: float
    depth_spread_m: float
    depth_predicted_m: float
    marker_error_m: float
    bias_m: float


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
        return _json(asdict(self))


def _json(value: Any) -> Any:
    if isinstance(value, float):
        return None if math.isnan(value) else value
    if isinstance(value, dict):
        return {k: _json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json(v) for v in value]
    return value


class _Averager:
    """N averaged noisy frames of a crop, at the whole frame's exposure."""

    def __init__(self, taker: FrameTaker, position: FloatArray) -> None:
        self.taker = taker
        self.position = position

    def exposure(self, clean: NDArray[np.uint8], roi: Any) -> Exposure | None:
        sensor = self.taker.sensor
        return None if sensor is None else sensor.auto_exposure(clean, self.position, roi)

    def mean(
        self,
        crop: NDArray[np.uint8],
        exposure: Exposure | None,
        n: int,
        rng: np.random.Generator,
    ) -> FloatArray:
        taker = self.taker
        total = np.zeros(crop.shape, dtype=np.float64)
        if taker.sensor is not None and exposure is not None:
            sensor = taker.sensor
            for _ in range(n):
                frame = sensor.capture(
                    crop, self.position, rng, channel=taker.channel, exposure=exposure, truth=False
                )
                total += frame.dn
            return total * (255.0 / sensor.parameters.max_dn / n)
        if taker.field is None:
            raise ArgumentError("noise.source is 'field' but the scenario has no field")
        sigma = float(taker.field.sigma(self.position[None, :])[0])
        per_channel = sigma / float(np.linalg.norm(CHANNELS[taker.channel]))
        for _ in range(n):
            noisy = crop + per_channel * rng.standard_normal(crop.shape)
            total += np.clip(np.rint(noisy), 0.0, 255.0)
        return total / n


def _point(
    n: int,
    observations: list[Any],
    depth_resolution: float,
    truth: FloatArray,
    repeats: int,
) -> PrecisionPoint:
    seen = [o for o in observations if o.observable]
    spreads: dict[str, float] = {}
    for eye in EYES:
        uv = np.array([o.detections[eye].centre for o in seen]).reshape(-1, 2)
        spreads[eye] = float(np.sqrt(uv.var(axis=0, ddof=1).sum())) if len(seen) > 1 else math.nan
    if len(seen) > 1:
        pos = np.array([o.position for o in seen])
        cam = np.array([o.camera_point for o in seen])
        precision = float(np.sqrt(np.trace(np.cov(pos.T, ddof=1))))
        depth_spread = float(np.std(cam[:, 2], ddof=1))
        disparity = np.array([o.detections["left"].u - o.detections["right"].u for o in seen])
        depth_predicted = depth_resolution * float(np.std(disparity, ddof=1))
        error = float(np.mean(np.linalg.norm(pos - truth, axis=1)))
        bias = float(np.linalg.norm(pos.mean(axis=0) - truth))
    else:
        precision = depth_spread = depth_predicted = error = bias = math.nan
    return PrecisionPoint(
        n=n,
        detected=len(seen) / repeats,
        centre_spread_px=spreads,
        precision_m=precision,
        depth_spread_m=depth_spread,
        depth_predicted_m=depth_predicted,
        marker_error_m=error,
        bias_m=bias,
    )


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
    try:
        clean = taker.render(data)
        position = taker.optical_centre(data)
        averager = _Averager(taker, position)
        exposures = {
            eye: averager.exposure(clean[eye], taker.metering_roi(data, eye)) for eye in EYES
        }
        sigma_true: dict[str, float] = {}
        for eye in EYES:
            exp = exposures[eye]
            if taker.sensor is not None and exp is not None:
                sigma_true[eye] = taker.sensor.sigma_true(clean[eye], exp, taker.channel)
            else:
                sigma_true[eye] = taker._field_sigma(position)
        base = observer.observe(data, {e: clean[e] for e in EYES})
        depth_resolution = observer.rig.depth_resolution(base.depth_m)
        rms = math.sqrt(sum(s * s for s in sigma_true.values()) / len(sigma_true))
        from etsearch.sim.frames import frames_needed

        p = positions[node]
        common: dict[str, Any] = {
            "node": int(node),
            "position": (float(p[0]), float(p[1]), float(p[2])),
            "depth_m": base.depth_m,
            "depth_resolution_m_per_px": depth_resolution,
            "sigma_true": sigma_true,
            "sigma_target": scenario.noise.sigma_target,
            "N_sigma": frames_needed(rms, scenario.noise.sigma_target),
            "repeats": int(repeats),
        }
        if not base.observable:
            return PrecisionResult(
                observable=False,
                reason=base.reason,
                marker_area_px=int(base.detections["left"].area_px),
                error_clean_m=math.nan,
                **common,
            )
        windows = {
            eye: _clip(base.windows[eye], observer.rig.height, observer.rig.width) for eye in EYES
        }
        crops = {eye: clean[eye][w[0] : w[1], w[2] : w[3]] for eye, w in windows.items()}
        offsets = {eye: (w[0], w[2]) for eye, w in windows.items()}
        total = repeats * sum(ns)
        done = 0
        points = []
        for n in ns:
            observations = []
            for _ in range(repeats):
                frames = {eye: averager.mean(crops[eye], exposures[eye], n, rng) for eye in EYES}
                observations.append(observer.observe(data, frames, windows, offsets))
                done += n
                if progress is not None:
                    progress(done, total)
            points.append(_point(n, observations, depth_resolution, base.truth, repeats))
    finally:
        taker.close()
    good = [(pt.n, pt.precision_m, pt.centre_spread_px["left"]) for pt in points]
    good = [g for g in good if g[1] > 0.0 and g[2] > 0.0]
    slope_p = (
        loglog_slope([g[0] for g in good], [g[1] for g in good]) if len(good) > 1 else math.nan
    )
    slope_c = (
        loglog_slope([g[0] for g in good], [g[2] for g in good]) if len(good) > 1 else math.nan
    )
    return PrecisionResult(
        observable=True,
        reason="",
        marker_area_px=int(base.detections["left"].area_px),
        error_clean_m=base.error_m,
        points=tuple(points),
        slope_precision=slope_p,
        slope_centre=slope_c,
        **common,
    )


def _clip(window: tuple[int, int, int, int] | None, h: int, w: int) -> tuple[int, int, int, int]:
    if window is None:
        raise ArgumentError("the marker's search window is off the frame")
    r0, r1, c0, c1 = window
    return max(r0, 0), min(r1, h), max(c0, 0), min(c1, w)
