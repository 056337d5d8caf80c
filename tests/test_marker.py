"""The marker detector and the stereo triangulation, on synthetic frames of known geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from etsearch.errors import ArgumentError, ImageError, ScenarioError
from etsearch.vision.marker import DetectorSettings, detect_marker
from etsearch.vision.stereo import StereoRig

RIG = StereoRig.from_sensor(
    focal_length_m=2.8e-3,
    sensor_width_m=5.23e-3,
    sensor_height_m=2.94e-3,
    resolution=(672, 376),
    baseline_m=0.120,
)


def draw_marker(
    shape: tuple[int, int],
    centre: tuple[float, float],
    radius_px: float,
    *,
    ring: bool = True,
    background: float = 110.0,
    supersample: int = 8,
) -> np.ndarray:
    """An RGB frame (float, 0–255) with a red disk of ``radius_px`` on a white ring.

    Each pixel's value is the area-weighted mean over ``supersample``² sub-pixels; pixel
    (row i, column j) covers [j, j + 1) × [i, i + 1), so its centre is (j + 0.5, i + 0.5).
    """
    h, w = shape
    s = supersample
    img = np.full((h, w, 3), background)
    outer = 3.33 * radius_px + 2.0
    r0, r1 = max(int(centre[1] - outer), 0), min(int(centre[1] + outer) + 1, h)
    c0, c1 = max(int(centre[0] - outer), 0), min(int(centre[0] + outer) + 1, w)
    if r1 <= r0 or c1 <= c0:
        return img
    offs = (np.arange(s) + 0.5) / s
    xs = (np.arange(c0, c1)[:, None] + offs[None, :]).ravel()
    ys = (np.arange(r0, r1)[:, None] + offs[None, :]).ravel()
    d2 = (xs[None, :] - centre[0]) ** 2 + (ys[:, None] - centre[1]) ** 2
    disk = (d2 <= radius_px**2).astype(float)
    annulus = ((d2 <= (3.33 * radius_px) ** 2) & (d2 > radius_px**2)).astype(float)
    if not ring:
        annulus[:] = 0.0
    rest = 1.0 - disk - annulus
    colours = {"disk": (210.0, 25.0, 25.0), "ring": (235.0, 235.0, 235.0)}
    for c in range(3):
        fine = disk * colours["disk"][c] + annulus * colours["ring"][c] + rest * background
        img[r0:r1, c0:c1, c] = fine.reshape(r1 - r0, s, c1 - c0, s).mean(axis=(1, 3))
    return img


@pytest.mark.parametrize("centre", [(40.0, 30.0), (40.37, 30.81), (41.5, 29.25)])
def test_centre_is_sub_pixel_on_a_clean_frame(centre: tuple[float, float]) -> None:
    det = detect_marker(draw_marker((64, 80), centre, 2.2))
    assert det.detected, det.reason
    assert abs(det.u - centre[0]) < 0.03 and abs(det.v - centre[1]) < 0.03
    assert det.ring_fraction >= 0.9


def test_a_half_pixel_convention_error_would_show() -> None:
    # the detector's (u, v) counts pixel centres at +0.5; the same disk drawn half a pixel away
    # is found half a pixel away, so a wrong convention cannot hide in the tolerance above
    a = detect_marker(draw_marker((64, 80), (40.0, 30.0), 2.2))
    b = detect_marker(draw_marker((64, 80), (40.5, 30.0), 2.2))
    assert b.u - a.u == pytest.approx(0.5, abs=0.03)


def test_not_observable_cases() -> None:
    frame = draw_marker((64, 80), (40.0, 30.0), 2.2)
    tiny = detect_marker(draw_marker((64, 80), (40.5, 30.5), 0.5))
    assert not tiny.detected and "min_area_px" in tiny.reason and math.isnan(tiny.u)
    outside = detect_marker(frame, window=(100, 140, 100, 140))
    assert not outside.detected and "outside" in outside.reason
    no_ring = detect_marker(draw_marker((64, 80), (40.0, 30.0), 2.2, ring=False))
    assert not no_ring.detected and "white ring" in no_ring.reason
    edge = detect_marker(draw_marker((64, 80), (1.5, 30.0), 2.2))
    assert not edge.detected and "edge" in edge.reason
    plain = detect_marker(np.full((64, 80, 3), 120.0))
    assert not plain.detected and "no red component" in plain.reason
    noisy = frame + np.random.default_rng(0).normal(0.0, 60.0, frame.shape)
    assert not detect_marker(noisy).detected  # drowned in noise: not a position


def test_bad_input_is_one_error() -> None:
    with pytest.raises(ImageError, match=r"\(H, W, 3\)"):
        detect_marker(np.zeros((10, 10)))
    with pytest.raises(ScenarioError, match=r"DetectorSettings\.min_ring = 1\.5"):
        DetectorSettings(min_ring=1.5)


def _spread(sigma: float, n: int, repeats: int, rng: np.random.Generator) -> float:
    clean = draw_marker((40, 40), (20.3, 19.6), 2.2)
    us = []
    for _ in range(repeats):
        avg = clean + rng.normal(0.0, sigma, size=(n, *clean.shape)).mean(axis=0)
        det = detect_marker(np.clip(np.rint(avg), 0, 255), settings=DetectorSettings())
        assert det.detected, det.reason
        us.append(det.u)
    return float(np.std(us, ddof=1))


def test_centre_spread_falls_as_one_over_root_n_and_grows_with_sigma() -> None:
    from etsearch.experiments.precision import loglog_slope

    rng = np.random.default_rng(3)
    ns = [1, 4, 16]
    spreads = [_spread(6.0, n, 80, rng) for n in ns]
    assert loglog_slope(ns, spreads) == pytest.approx(-0.5, abs=0.1)
    sigmas = [3.0, 6.0, 12.0]
    by_sigma = [_spread(s, 1, 80, rng) for s in sigmas]
    assert loglog_slope(sigmas, by_sigma) == pytest.approx(1.0, abs=0.15)


def test_the_slope_check_can_fail() -> None:
    from etsearch.experiments.precision import loglog_slope

    # averaging N copies of one noisy frame buys nothing: the slope is 0, not −1/2
    assert loglog_slope([1, 4, 16], [0.1, 0.1, 0.1]) == pytest.approx(0.0)
    with pytest.raises(ArgumentError):
        loglog_slope([1], [0.1])


def _stereo_pair(point: np.ndarray, rig: StereoRig) -> dict[str, np.ndarray]:
    left, right = rig.project(point)
    radius = rig.fx * 0.006 / point[2]
    shape = (rig.height, rig.width)
    return {
        "left": draw_marker(shape, tuple(left[0]), radius),
        "right": draw_marker(shape, tuple(right[0]), radius),
    }


def _triangulate(frames: dict[str, np.ndarray], rig: StereoRig) -> np.ndarray:
    dets = {eye: detect_marker(img) for eye, img in frames.items()}
    assert all(d.detected for d in dets.values())
    return rig.triangulate(dets["left"].centre, dets["right"].centre)


@pytest.mark.parametrize("point", [(0.05, -0.03, 0.9), (-0.12, 0.08, 1.3)])
def test_triangulation_recovers_a_known_point(point: tuple[float, float, float]) -> None:
    p = np.array(point)
    frames = _stereo_pair(p, RIG)
    estimate = _triangulate(frames, RIG)
    # a 0.03 px centre error is z²/(f b) · 0.03 ≈ 1 mm of depth at 1.3 m
    assert np.linalg.norm(estimate - p) < 2.5e-3
    # exact image points give the point back to rounding
    left, right = RIG.project(p)
    assert np.allclose(RIG.triangulate(left[0], right[0]), p, atol=1e-9)
    assert RIG.depth_resolution(1.3) == pytest.approx(1.3**2 / (RIG.fx * 0.12))


def test_a_wrong_baseline_is_caught_by_the_error() -> None:
    p = np.array([0.05, -0.03, 0.9])
    frames = _stereo_pair(p, RIG)
    wrong = StereoRig(RIG.fx, RIG.fy, RIG.cx, RIG.cy, 0.10, RIG.width, RIG.height)
    # depth scales with the baseline: 0.9 m · (1 − 0.10 / 0.12) = 15 cm
    assert np.linalg.norm(_triangulate(frames, wrong) - p) > 0.1


def test_saturated_fraction_counts_clipped_pixels() -> None:
    from etsearch.vision.exposure import saturated_fraction

    frame = np.full((10, 20, 3), 100, dtype=np.uint8)
    frame[:2, :, 0] = 255  # two rows clipped in red only: still clipped
    assert saturated_fraction(frame) == pytest.approx(0.2)
    assert saturated_fraction(frame, (0, 4, 0, 20)) == pytest.approx(0.5)
    assert saturated_fraction(frame, (5, 10, 0, 20)) == 0.0
    assert math.isnan(saturated_fraction(frame, (50, 60, 0, 5)))
    assert saturated_fraction(frame.astype(float) * 4.0, full_scale=1023.0) == 0.0
    with pytest.raises(ImageError):
        saturated_fraction(np.zeros(5))


def _bright_patch_frame() -> np.ndarray:
    frame = np.full((100, 100, 3), 60, dtype=np.uint8)  # a grey scene at 24 % ...
    frame[40:50, 40:60] = 255  # ... and a white patch, 20 % of the 20 x 50 region below
    return frame


def test_the_highlight_limit_keeps_the_region_out_of_saturation() -> None:
    from etsearch.vision.exposure import HighlightProtectingSensor, saturated_fraction
    from etsearch.vision.sensor import SensorParameters

    params = SensorParameters(metering="marker")
    frame, roi = _bright_patch_frame(), (35, 55, 25, 75)
    plain = HighlightProtectingSensor(params, max_saturated_fraction=1.0)
    limited = HighlightProtectingSensor(params)
    rng = np.random.default_rng(0)
    fractions = {}
    for name, sensor in (("plain", plain), ("limited", limited)):
        shot = sensor.capture(frame, (0.0, 0.0, 0.0), rng, roi=roi)
        fractions[name] = saturated_fraction(shot.dn, roi)
    # metering the region's mean to 45 % puts the white patch far past full scale ...
    assert fractions["plain"] == pytest.approx(0.2, abs=0.01)
    # ... the limit lowers the gain, then the time, until at most 1 % of the region clips
    assert fractions["limited"] <= 0.01
    a = plain.auto_exposure(frame, (0.0, 0.0, 0.0), roi)
    b = limited.auto_exposure(frame, (0.0, 0.0, 0.0), roi)
    assert b.gain * b.exposure_s < a.gain * a.exposure_s and b.metered == a.metered
    # where nothing would clip, the limit leaves the exposure alone
    dim = np.full((100, 100, 3), 60, dtype=np.uint8)
    assert limited.auto_exposure(dim, (0.0, 0.0, 0.0), roi) == plain.auto_exposure(
        dim, (0.0, 0.0, 0.0), roi
    )


def test_the_highlight_limit_is_validated() -> None:
    from etsearch.errors import SensorError
    from etsearch.vision.exposure import HighlightProtectingSensor

    with pytest.raises(SensorError, match="max_saturated_fraction"):
        HighlightProtectingSensor(max_saturated_fraction=1.5)
