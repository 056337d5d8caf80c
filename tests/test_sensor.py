"""The sensor model: ground truth against Monte Carlo, auto-exposure, interference, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from etsearch.errors import EtsearchError, ScenarioError
from etsearch.vision.sensor import (
    GREY_WEIGHTS,
    Interferer,
    Sensor,
    SensorParameters,
    clipped_normal_variance,
)


def _scene() -> np.ndarray:
    img = np.zeros((48, 64, 3), np.uint8)
    img[:, :20] = (40, 60, 30)
    img[:, 20:44] = (150, 140, 160)
    img[:, 44:] = (250, 245, 240)
    return img


def test_clipped_normal_variance_matches_sampling(rng: np.random.Generator) -> None:
    for mu, sd, lo, hi in [(0.0, 1.0, -10.0, 10.0), (0.0, 1.0, 0.0, 5.0), (4.5, 2.0, 0.0, 5.0)]:
        x = np.clip(rng.normal(mu, sd, 400_000), lo, hi)
        assert clipped_normal_variance(mu, sd * sd, lo, hi) == pytest.approx(x.var(), rel=0.01)
    # half-normal at the clip: (1 - 1/π) / 2
    assert clipped_normal_variance(0.0, 1.0, 0.0, 1e9) == pytest.approx((1 - 1 / math.pi) / 2)


def test_per_pixel_variance_matches_monte_carlo(rng: np.random.Generator) -> None:
    sensor = Sensor(interferers=(Interferer(position=(0.0, 0.0, 0.0), sigma=4.0, falloff_m=1.0),))
    img = _scene()
    pos = (1.0, 0.0, 0.0)
    exposure = sensor.auto_exposure(img, pos)
    frames = np.stack(
        [
            sensor.capture(img, pos, rng, exposure=exposure).image_255 @ np.array(GREY_WEIGHTS)
            for _ in range(300)
        ]
    )
    empirical = frames.var(axis=0)
    model = sensor.variance_map(img, exposure)
    for sl in (np.s_[:, :20], np.s_[:, 20:44], np.s_[:, 44:]):
        assert empirical[sl].mean() == pytest.approx(model[sl].mean(), rel=0.03)
    assert sensor.sigma_true(img, exposure) == pytest.approx(np.sqrt(empirical.mean()), rel=0.03)


def test_frame_dtype_and_bit_depth(rng: np.random.Generator) -> None:
    img = _scene()
    f8 = Sensor().capture(img, (1, 0, 0), rng)
    assert f8.dn.dtype == np.uint8 and f8.dn.shape == img.shape and f8.bits == 8
    f12 = Sensor(SensorParameters(bits=12)).capture(img, (1, 0, 0), rng)
    assert f12.dn.dtype == np.uint16 and int(f12.dn.max()) <= 4095
    assert f12.image_255.max() <= 255.0 and f12.display.dtype == np.uint8
    # finer quantisation: less quantisation noise, same σ otherwise
    assert f12.sigma_true == pytest.approx(f8.sigma_true, rel=0.05)


def test_darker_view_gets_more_gain_and_more_noise() -> None:
    sensor = Sensor()
    bright = np.full((32, 32, 3), 180, np.uint8)
    dark = np.full((32, 32, 3), 45, np.uint8)
    eb, ed = sensor.auto_exposure(bright, (0, 0, 0)), sensor.auto_exposure(dark, (0, 0, 0))
    assert ed.gain > eb.gain and ed.exposure_s >= eb.exposure_s
    assert sensor.sigma_true(dark, ed) > sensor.sigma_true(bright, eb)
    # both land on the target level (a flat view): mean DN = ae_target of full scale
    for img, e in ((bright, eb), (dark, ed)):
        mean_dn = e.system_gain * 0.6 * 1e5 * e.exposure_s * img[0, 0, 0] / 255.0
        assert mean_dn == pytest.approx(0.45 * 255, rel=1e-9)


def test_exposure_before_gain_and_gain_cap() -> None:
    sensor = Sensor(SensorParameters(max_gain_db=12.0, photon_flux=1e6))
    very_bright = sensor.auto_exposure(np.full((8, 8, 3), 255, np.uint8), (0, 0, 0))
    assert very_bright.gain == 1.0 and very_bright.exposure_s < 1 / 30
    black = sensor.auto_exposure(np.zeros((8, 8, 3), np.uint8), (0, 0, 0))
    assert black.exposure_s == pytest.approx(1 / 30) and black.gain_db == pytest.approx(12.0)


def test_marker_metering_uses_the_region() -> None:
    sensor = Sensor(SensorParameters(metering="marker"))
    img = np.full((40, 40, 3), 200, np.uint8)
    img[:10, :10] = 20
    roi = sensor.auto_exposure(img, (0, 0, 0), roi=(0, 10, 0, 10))
    whole = sensor.auto_exposure(img, (0, 0, 0))  # no region: the centre
    assert roi.metered == pytest.approx(20 / 255) and whole.metered == pytest.approx(200 / 255)
    with pytest.raises(EtsearchError, match="metering region"):
        sensor.auto_exposure(img, (0, 0, 0), roi=(50, 60, 0, 10))


def test_interference_falls_off_with_distance() -> None:
    src = Interferer(position=(0.0, 0.0, 0.0), sigma=6.0, falloff_m=0.5)
    d = np.array([[0, 0, 0], [0.5, 0, 0], [1.5, 0, 0]], float)
    assert src.sigma_at(d) == pytest.approx([6.0, 3.0, 0.6])
    sensor = Sensor(interferers=(src, Interferer(position=(3, 0, 0), sigma=8.0, falloff_m=0.5)))
    assert sensor.interference_sigma((0.5, 0, 0)) == pytest.approx(math.hypot(3.0, 8.0 / 26.0))


def test_shot_noise_is_poisson(rng: np.random.Generator) -> None:
    """With no read noise, interference or dark current, electrons are Poisson at unit gain."""
    p = SensorParameters(read_noise_e=0.0, dark_current_e_s=0.0, bits=12, full_well_e=4095.0)
    sensor = Sensor(p)
    img = np.full((200, 200, 3), 100, np.uint8)
    e = sensor.auto_exposure(img, (0, 0, 0))
    frame = sensor.capture(img, (0, 0, 0), rng, exposure=e)
    electrons = frame.dn[..., 1].astype(float) / e.system_gain
    mean_e = 0.6 * 1e5 * e.exposure_s * 100 / 255
    if e.gain == 1.0:  # K = 1 DN/e-: the counts are Poisson(mean_e), rounded
        assert stats.kstest(electrons.ravel(), stats.poisson(mean_e).cdf).pvalue > 1e-3
    assert electrons.var() == pytest.approx(mean_e, rel=0.05)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"bits": 9}, "bits"),
        ({"metering": "spot"}, "metering"),
        ({"exposure_min_s": 1.0}, "exposure_min_s"),
        ({"photon_flux": 0.0}, "photon_flux"),
    ],
)
def test_bad_parameters_name_the_field(kwargs: dict, match: str) -> None:
    with pytest.raises(EtsearchError, match=match):
        SensorParameters(**kwargs)


def test_parameters_take_the_physical_rules() -> None:
    """η is a probability (EMVA 1288): 2 electrons per photon is refused, naming the field."""
    with pytest.raises(ScenarioError, match=r"SensorParameters\.quantum_efficiency = 2\.0"):
        SensorParameters(quantum_efficiency=2.0)
    with pytest.raises(ScenarioError, match="ae_target"):
        SensorParameters(ae_target=1.0)
    with pytest.raises(ScenarioError, match="falloff_m"):
        Interferer(position=(0.0, 0.0, 0.0), sigma=1.0, falloff_m=0.0)
    assert SensorParameters(quantum_efficiency=1.0).quantum_efficiency == 1.0


def test_bad_frames_and_channels(rng: np.random.Generator) -> None:
    sensor = Sensor()
    with pytest.raises(EtsearchError, match=r"shape \(H, W, 3\)"):
        sensor.auto_exposure(np.zeros((4, 4), np.uint8), (0, 0, 0))
    img = _scene()
    e = sensor.auto_exposure(img, (0, 0, 0))
    with pytest.raises(EtsearchError, match="grey, red, green, blue"):
        sensor.variance_map(img, e, "purple")
    with pytest.raises(EtsearchError, match=">= 1"):
        sensor.average(img, (0, 0, 0), rng, 0)


def test_average_reduces_sigma_by_sqrt_n(rng: np.random.Generator) -> None:
    sensor = Sensor()
    img = _scene()
    w = np.array(GREY_WEIGHTS)
    a1, e = sensor.average(img, (0, 0, 0), rng, 16)
    a2, _ = sensor.average(img, (0, 0, 0), rng, 16)
    achieved = np.std((a1 - a2) @ w) / math.sqrt(2)
    assert achieved == pytest.approx(sensor.sigma_true(img, e) / 4, rel=0.05)


# --- σ_true from the frame's histogram: exact, and the same numbers as pixel by pixel -------


@pytest.mark.parametrize("bits", [8, 10, 12])
@pytest.mark.parametrize("channel", ["grey", "red", "blue"])
@pytest.mark.parametrize("stride", [1, 2, 3])
def test_sigma_true_from_levels_is_the_per_pixel_rms(bits: int, channel: str, stride: int) -> None:
    rng = np.random.default_rng(bits + stride)
    img = rng.integers(0, 256, size=(61, 83, 3), dtype=np.uint8)  # every level, clipped too
    img[:8] = 255
    sensor = Sensor(
        SensorParameters(bits=bits),
        (Interferer(position=(0.0, 0.0, 0.0), sigma=3.0, falloff_m=0.5),),
    )
    exposure = sensor.auto_exposure(img, (0.4, 0.0, 0.0))
    per_pixel = float(np.sqrt(sensor.variance_map(img, exposure, channel, stride=stride).mean()))
    assert sensor.sigma_true(img, exposure, channel, stride=stride) == pytest.approx(
        per_pixel, rel=1e-12
    )
    # each level's variance is the per-pixel model's at that level
    levels = np.arange(256, dtype=np.uint8)
    flat = np.stack([levels] * 3, axis=-1)[None]
    np.testing.assert_allclose(
        sensor.level_variances(exposure),
        sensor.variance_map(flat, exposure, "red")[0],
        rtol=1e-15,
    )


def test_sigma_true_of_a_float_frame_goes_pixel_by_pixel() -> None:
    img = _scene()
    sensor = Sensor()
    exposure = sensor.auto_exposure(img, (1.0, 0.0, 0.0))
    as_float = img.astype(np.float64)
    assert sensor.sigma_true(as_float, exposure) == pytest.approx(
        sensor.sigma_true(img, exposure), rel=1e-12
    )
    # the histogram is of this frame: a darker frame is another σ
    assert sensor.sigma_true(img // 2, exposure) != pytest.approx(sensor.sigma_true(img, exposure))
