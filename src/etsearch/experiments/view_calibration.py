"""How much the orientation changes what the camera measures: the analytic view terms checked.

:func:`view_calibration` picks positions of a pose scenario where every orientation is a pose
(the frame check off), renders each pose in the MuJoCo cell, and measures there the marker's
precision (``noise.precision_repeats`` captures) and the frame's σ̂. It reports, per orientation,
the ratio of each to the same position's ``down`` measurement, and what the analytic world's view
factor (:func:`etsearch.vision.view_terms.view_factor`) predicts for the same poses at several
depth exponents k; ``etsearch bench views`` prints it. The measured ratios are what
:data:`etsearch.vision.view_terms.DEFAULT_DEPTH_EXPONENT` was chosen from.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from etsearch.choices import LensModel
from etsearch.config.scenario import load_scenario
from etsearch.errors import ArgumentError

__all__ = ["OrientationRatio", "ViewCalibration", "view_calibration"]

FloatArray = np.ndarray


@dataclass(frozen=True)
class OrientationRatio:
    """One orientation's measurements against ``down`` at the same positions.

    Attributes:
        orientation: Its name.
        precision_ratio_mean, precision_ratio_sd: Mean and standard deviation over the
            positions of precision / precision looking down [-] (positions where both found
            the marker).
        precision_ratio_se: The mean's standard error [-].
        sigma_ratio_mean, sigma_ratio_sd: The same for the frame's σ̂ [-].
        undetected: Positions where this orientation did not find the marker.
        range_correlation: Correlation of the precision with the marker's range over the
            positions [-].
        predicted: The analytic view factor's mean over the same positions, per depth exponent
            k (the keys, as text) [-].
    """

    orientation: str
    precision_ratio_mean: float
    precision_ratio_sd: float
    precision_ratio_se: float
    sigma_ratio_mean: float
    sigma_ratio_sd: float
    undetected: int
    range_correlation: float
    predicted: dict[str, float]


@dataclass(frozen=True)
class ViewCalibration:
    """The measurements of :func:`view_calibration`.

    Attributes:
        scenario: The scenario's name.
        positions: Positions measured.
        repeats: Captures per precision measurement.
        orientations: One entry per orientation, ``down`` first.
    """

    scenario: str
    positions: int
    repeats: int
    orientations: tuple[OrientationRatio, ...]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view (a figure that could not be measured is null)."""
        return _no_nan(asdict(self))


def _no_nan(value: Any) -> Any:
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _no_nan(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_no_nan(v) for v in value]
    return value


def _ratio(a: FloatArray, b: FloatArray) -> FloatArray:
    ok = np.isfinite(a) & np.isfinite(b) & (b > 0.0)
    out: FloatArray = a[ok] / b[ok]
    return out


def view_calibration(
    path: str,
    overrides: Sequence[str] = (),
    positions: int = 30,
    *,
    exponents: Sequence[float] = (0.0, 1.0, 2.0),
    seed: int = 7,
    progress: Callable[[int, int], None] | None = None,
) -> ViewCalibration:
    """Measure each orientation against ``down`` at ``positions`` positions (module docstring).

    Args:
        path: A pose scenario's file or bundled name (its ``space.orientations`` list
            ``down`` first and more); its frame margin is set to 0 here, the objective to
            ``precision``, and its ``noise.precision_repeats`` captures make each precision.
        overrides: ``--set`` overrides.
        positions: Positions to measure, >= 2.
        exponents: Depth exponents k to predict with.
        seed: Seeds the choice of positions and each measurement's noise.
        progress: Called as ``progress(done, total)`` after each position.

    Raises:
        ArgumentError: ``down`` alone, no ``down``, or fewer than two positions to measure.
    """
    from etsearch.robot.space import CAMERA_DOWN_ROTATION
    from etsearch.search.setup import setup_search
    from etsearch.vision.view_terms import view_factor

    extra = [*overrides, "space.marker_margin_px=0", "noise.objective=precision"]
    scenario = load_scenario(path, extra)
    setup = setup_search(scenario)
    nodes = setup.nodes
    names = nodes.orientations
    if names[0] != "down" or len(names) < 2:
        raise ArgumentError(
            f"scenario {scenario.name!r}: space.orientations must start with down and list "
            f"more; got {list(names)}"
        )
    n, k = nodes.positions_ideal(), len(names)
    assert nodes.rotations is not None  # more than down: a pose grid
    everywhere = np.flatnonzero(nodes.realistic.reshape(k, n).all(axis=0))
    if positions < 2 or everywhere.size < 2:
        raise ArgumentError(f"positions = {positions}: need at least 2 (and 2 such positions)")
    pick = np.random.default_rng(seed).choice(
        everywhere, size=min(positions, everywhere.size), replace=False
    )
    precision, sigma, found = _measure(scenario, setup, pick, seed, progress)
    centres = nodes.positions[pick]
    marker = scenario.marker_position()
    reach = np.linalg.norm(centres - marker, axis=1)
    lens = scenario.lens
    fall_off = None if lens.model == LensModel.NONE else lens.fall_off()
    out = []
    for o, name in enumerate(names):
        rot = nodes.rotations[o * n + pick]
        rp, rs = _ratio(precision[o], precision[0]), _ratio(sigma[o], sigma[0])
        ok = np.isfinite(precision[o])
        corr = float(np.corrcoef(reach[ok], precision[o][ok])[0, 1]) if ok.sum() > 2 else np.nan
        predicted = {
            f"{e:g}": float(
                view_factor(centres, rot, CAMERA_DOWN_ROTATION, marker, fall_off, e).mean()
            )
            for e in exponents
        }
        out.append(
            OrientationRatio(
                orientation=name,
                precision_ratio_mean=float(rp.mean()) if rp.size else np.nan,
                precision_ratio_sd=float(rp.std()) if rp.size else np.nan,
                precision_ratio_se=float(rp.std() / np.sqrt(rp.size)) if rp.size else np.nan,
                sigma_ratio_mean=float(rs.mean()) if rs.size else np.nan,
                sigma_ratio_sd=float(rs.std()) if rs.size else np.nan,
                undetected=int((~found[o]).sum()),
                range_correlation=corr,
                predicted=predicted,
            )
        )
    repeats = int(scenario.noise.precision_repeats)
    return ViewCalibration(scenario.name, int(pick.size), repeats, tuple(out))


def _measure(
    scenario: Any,
    setup: Any,
    pick: np.ndarray,
    seed: int,
    progress: Callable[[int, int], None] | None,
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Precision [m], σ̂ [DN] and whether the marker was found, shape (orientations, positions)."""
    from etsearch.search.seeded import scenario_field
    from etsearch.sim.world import MujocoWorld

    nodes = setup.nodes
    n, k = nodes.positions_ideal(), len(nodes.orientations)
    index = np.full(nodes.nodes_ideal, -1)
    index[nodes.realistic] = np.arange(nodes.nodes_realistic)
    world = MujocoWorld(
        scenario, setup.positions, setup.configurations, setup.rows, scenario_field(scenario)
    )
    precision = np.full((k, pick.size), np.nan)
    sigma = np.full((k, pick.size), np.nan)
    found = np.zeros((k, pick.size), dtype=bool)
    try:
        for j, i in enumerate(pick):
            for o in range(k):
                node = int(index[o * n + i])
                world.begin(node)
                m = world.measure(node, np.random.default_rng([seed, j]))
                s = m.summary
                sigma[o, j] = m.sigma_estimate
                found[o, j] = bool(s is not None and s.marker_detected)
                if s is not None and s.precision_m is not None:
                    precision[o, j] = s.precision_m
            if progress is not None:
                progress(j + 1, pick.size)
    finally:
        world.close()
    return precision, sigma, found
