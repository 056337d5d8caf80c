"""Noise estimators: ground truth with seeded noise, shapes, errors, the CLI, and behaviour."""

from __future__ import annotations

import dataclasses
import json
import sys
import tracemalloc

import cv2
import numpy as np
import pytest
import skimage.data
from skimage.color import rgb2gray
from typer.testing import CliRunner

import etsearch.vision.noise as noise
from etsearch.cli.app import app, main
from etsearch.errors import EtsearchError, ImageError
from etsearch.vision.noise import (
    ESTIMATOR_NAMES,
    ESTIMATORS,
    GREY_WEIGHTS,
    NoiseEstimate,
    estimate_sigma,
    read_image,
    to_channel,
)
from etsearch.vision.noise._patches import window_sums

liu_module = sys.modules["etsearch.vision.noise.liu2013"]
SINGLE = ("liu2013", "immerkaer", "wavelet_mad", "chen2015")


def smooth_image(shape: tuple[int, int] = (256, 256)) -> np.ndarray:
    """A smooth float image on the 0–255 scale: a ramp and a slow wave, in [40, 215]."""
    y, x = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    return 60.0 + 0.25 * x + 0.2 * y + 20.0 * np.sin(x / 23.0) * np.cos(y / 31.0)


def blocks_image(shape: tuple[int, int] = (270, 480)) -> np.ndarray:
    """A piecewise-flat image with sharp edges, like the cell's renders, in [60, 200]."""
    rng = np.random.default_rng(7)
    levels = rng.uniform(60.0, 200.0, size=(9, 16))
    cells = np.kron(levels, np.ones((30, 30)))
    return cells[: shape[0], : shape[1]]


def noisy(clean: np.ndarray, sigma: float, seed: int, clip: bool = False) -> np.ndarray:
    out = clean + sigma * np.random.default_rng(seed).standard_normal(clean.shape)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8) if clip else out


# --- registry and API -------------------------------------------------------------------


def test_registry_names_are_the_contract() -> None:
    assert set(ESTIMATORS) == {"liu2013", "immerkaer", "wavelet_mad", "chen2015", "two_frame"}
    assert tuple(ESTIMATORS) == ESTIMATOR_NAMES
    assert ESTIMATOR_NAMES[0] == "liu2013"
    assert GREY_WEIGHTS == (0.2125, 0.7154, 0.0721)


def test_every_public_name_imports() -> None:
    for name in noise.__all__:
        assert hasattr(noise, name), name


def test_noise_estimate_is_frozen_and_serialises() -> None:
    est = estimate_sigma(noisy(smooth_image(), 5.0, 0))
    assert isinstance(est, NoiseEstimate)
    with pytest.raises(dataclasses.FrozenInstanceError):
        est.sigma = 1.0  # type: ignore[misc]
    d = est.to_dict()
    assert set(d) == {"sigma", "estimator", "channel", "patches"}
    assert d["estimator"] == "liu2013" and d["channel"] == "grey"
    assert isinstance(d["patches"], int) and d["patches"] > 0
    json.dumps(d)


@pytest.mark.parametrize("name", ESTIMATOR_NAMES)
def test_signature_and_result_types(name: str) -> None:
    img = noisy(smooth_image(), 5.0, 1)
    est = ESTIMATORS[name](img, noisy(smooth_image(), 5.0, 2), channel="grey")
    assert est.estimator == name
    assert isinstance(est.sigma, float) and est.sigma >= 0.0
    if name in ("liu2013", "chen2015"):
        assert isinstance(est.patches, int) and est.patches > 0
    else:
        assert est.patches is None


# --- ground truth -----------------------------------------------------------------------


@pytest.mark.parametrize("sigma", [2.0, 5.0, 10.0, 20.0])
@pytest.mark.parametrize("name", SINGLE)
def test_known_sigma_on_a_smooth_image(name: str, sigma: float) -> None:
    tol = {"liu2013": 0.05, "immerkaer": 0.08, "wavelet_mad": 0.08, "chen2015": 0.10}[name]
    est = estimate_sigma(noisy(smooth_image(), sigma, 11), name).sigma
    assert est == pytest.approx(sigma, rel=tol)


@pytest.mark.parametrize("sigma", [2.0, 5.0, 10.0, 20.0])
def test_liu2013_bias_is_below_2_percent(sigma: float) -> None:
    """Mean of σ̂/σ over 8 seeded images of known σ within 2 % (measured: within 0.03 %).

    One image may miss by 1 % (σ̂/σ has a spread of about 0.6 % here), so the 5 % checks above
    would pass an estimator that is 4 % high; the mean over seeds resolves the bias itself.
    """
    clean = smooth_image()
    ratios = [
        estimate_sigma(noisy(clean, sigma, seed), "liu2013").sigma / sigma for seed in range(8)
    ]
    assert abs(float(np.mean(ratios)) - 1.0) <= 0.02


@pytest.mark.parametrize("clip", [False, True])
@pytest.mark.parametrize("sigma", [5.0, 10.0, 30.0])
def test_liu2013_on_flat_regions_with_edges(sigma: float, clip: bool) -> None:
    est = estimate_sigma(noisy(blocks_image(), sigma, 3, clip=clip))
    assert est.sigma == pytest.approx(sigma, rel=0.05)


def test_liu2013_clipping_guard_on_a_bright_image() -> None:
    """Half the image at 250: clipping shrinks its noise, and those patches are left out."""
    clean = np.full((256, 256), 250.0)
    clean[:, :128] = 120.0
    est = estimate_sigma(noisy(clean, 20.0, 5, clip=True)).sigma
    assert est == pytest.approx(20.0, rel=0.05)


@pytest.mark.parametrize("sigma", [5.0, 20.0])
def test_liu2013_beats_wavelet_on_texture(sigma: float) -> None:
    clean = skimage.data.gravel().astype(float)
    img = noisy(clean, sigma, 17)
    liu = abs(estimate_sigma(img, "liu2013").sigma / sigma - 1.0)
    wav = abs(estimate_sigma(img, "wavelet_mad").sigma / sigma - 1.0)
    assert liu < wav


def test_two_frame_recovers_sigma() -> None:
    clean = skimage.data.brick().astype(float)
    est = estimate_sigma(noisy(clean, 7.0, 1), "two_frame", second=noisy(clean, 7.0, 2))
    assert est.sigma == pytest.approx(7.0, rel=0.02)


@pytest.mark.parametrize("name", ESTIMATOR_NAMES)
def test_clean_flat_image_has_no_noise(name: str) -> None:
    flat = np.full((64, 96), 117.0)
    assert ESTIMATORS[name](flat, flat).sigma == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("name", SINGLE)
def test_scale_equivariance_on_float_images(name: str) -> None:
    img = noisy(smooth_image(), 6.0, 4)
    a = estimate_sigma(img, name).sigma
    b = estimate_sigma(3.0 * img, name).sigma
    assert b == pytest.approx(3.0 * a, rel=1e-6)


@pytest.mark.parametrize("name", ESTIMATOR_NAMES)
def test_deterministic(name: str) -> None:
    img = noisy(smooth_image(), 4.0, 9, clip=True)
    second = noisy(smooth_image(), 4.0, 10, clip=True)
    assert ESTIMATORS[name](img, second) == ESTIMATORS[name](img, second)


def test_input_is_not_modified() -> None:
    img = noisy(smooth_image(), 4.0, 9, clip=True)
    before = img.copy()
    for name in SINGLE:
        estimate_sigma(img, name)
    np.testing.assert_array_equal(img, before)


# --- channels ---------------------------------------------------------------------------


def test_grey_channel_is_skimage_rgb2gray() -> None:
    rgb = skimage.data.astronaut()
    grey = to_channel(rgb, "grey")
    assert grey.dtype == np.float64 and grey.shape == rgb.shape[:2]
    np.testing.assert_allclose(grey / 255.0, rgb2gray(rgb), atol=1e-12)


def test_colour_channels_are_rgb_order() -> None:
    rgb = np.zeros((4, 5, 3), dtype=np.uint8)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 10, 20, 30
    assert to_channel(rgb, "red")[0, 0] == 10.0
    assert to_channel(rgb, "green")[0, 0] == 20.0
    assert to_channel(rgb, "blue")[0, 0] == 30.0
    assert to_channel(rgb, "grey")[0, 0] == pytest.approx(0.2125 * 10 + 0.7154 * 20 + 0.0721 * 30)


def test_per_channel_and_grey_sigma() -> None:
    """Independent noise σ_c per channel: the grey channel has σ² = Σ w_c² σ_c²."""
    rng = np.random.default_rng(21)
    clean = np.stack([smooth_image()] * 3, axis=2)
    sig = np.array([4.0, 8.0, 12.0])
    img = clean + sig * rng.standard_normal(clean.shape)
    for k, channel in enumerate(("red", "green", "blue")):
        assert estimate_sigma(img, channel=channel).sigma == pytest.approx(sig[k], rel=0.05)
    expected = float(np.sqrt(np.sum(np.square(GREY_WEIGHTS) * sig**2)))
    assert estimate_sigma(img, channel="grey").sigma == pytest.approx(expected, rel=0.05)


def test_uint16_image_gives_sigma_on_its_own_scale() -> None:
    img8 = noisy(smooth_image(), 5.0, 6)
    img16 = np.clip(np.rint(img8 * 257.0), 0, 65535).astype(np.uint16)
    assert estimate_sigma(img16).sigma / 257.0 == pytest.approx(5.0, rel=0.05)


# --- errors -----------------------------------------------------------------------------


def test_unknown_estimator_names_the_choices() -> None:
    with pytest.raises(ImageError, match=r"estimator 'nope'.*liu2013, immerkaer"):
        estimate_sigma(smooth_image(), "nope")


@pytest.mark.parametrize(
    ("image", "channel", "match"),
    [
        (np.zeros((32, 32)), "cyan", "channel 'cyan'.*grey, red, green, blue"),
        (np.zeros((32, 32)), "red", "needs an \\(H, W, 3\\) RGB image"),
        (np.zeros((32, 32, 4)), "grey", "shape \\(32, 32, 4\\)"),
        (np.zeros(32), "grey", "shape \\(32,\\)"),
        (np.array([["a"]]), "grey", "dtype"),
        (np.full((32, 32), np.nan), "grey", "NaN"),
    ],
)
def test_bad_images_and_channels(image: np.ndarray, channel: str, match: str) -> None:
    with pytest.raises(ImageError, match=match):
        to_channel(image, channel)
    with pytest.raises(EtsearchError):
        estimate_sigma(image, channel=channel)


@pytest.mark.parametrize("name", SINGLE)
def test_too_small_image(name: str) -> None:
    with pytest.raises(ImageError, match="too small"):
        estimate_sigma(np.zeros((2, 2)), name)


def test_two_frame_needs_a_matching_second_frame() -> None:
    img = smooth_image()
    with pytest.raises(ImageError, match="second"):
        estimate_sigma(img, "two_frame")
    with pytest.raises(ImageError, match="shape"):
        estimate_sigma(img, "two_frame", second=img[:10])


# --- behaviour of liu2013 at 1080p: bounded memory, no Python loop over patches ---------


def test_liu2013_memory_is_bounded_at_1080p() -> None:
    frame = noisy(np.kron(np.ones((36, 64)), np.full((30, 30), 128.0)), 5.0, 8)
    tracemalloc.start()
    try:
        est = estimate_sigma(frame)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert est.patches is not None and est.patches <= liu_module.MAX_PATCHES
    # the frame itself is 16.6 MB; the sampled patches at most 52 MB, plus one masked copy
    assert peak < 200e6
    assert est.sigma == pytest.approx(5.0, rel=0.05)


def _python_calls(fn, *args) -> int:  # type: ignore[no-untyped-def]
    count = 0

    def profiler(frame, event, arg):  # type: ignore[no-untyped-def]
        nonlocal count
        if event == "call":
            count += 1

    sys.setprofile(profiler)
    try:
        fn(*args)
    finally:
        sys.setprofile(None)
    return count


def test_liu2013_does_not_loop_in_python_over_patches() -> None:
    """Python-level calls do not grow with the image: 16 times the patches, same calls."""
    small = noisy(smooth_image((128, 128)), 5.0, 1)
    large = noisy(smooth_image((512, 512)), 5.0, 1)
    estimate_sigma(small)  # imports and caches first
    calls_small = _python_calls(estimate_sigma, small)
    calls_large = _python_calls(estimate_sigma, large)
    assert calls_large < 2 * calls_small + 50
    assert calls_large < 5000


# --- files and the CLI ------------------------------------------------------------------


@pytest.fixture(scope="module")
def image_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[str, float]]:
    """Noisy test images on disk and their grey-channel σ on the 0–255 scale."""
    folder = tmp_path_factory.mktemp("images")
    rng = np.random.default_rng(31)
    clean = smooth_image()
    out = {}
    grey8 = np.clip(np.rint(clean + 5.0 * rng.standard_normal(clean.shape)), 0, 255)
    cv2.imwrite(str(folder / "grey8.png"), grey8.astype(np.uint8))
    out["grey8"] = (str(folder / "grey8.png"), 5.0)
    rgb = np.stack([clean] * 3, axis=2) + 6.0 * rng.standard_normal((*clean.shape, 3))
    bgr = np.clip(np.rint(rgb[:, :, ::-1]), 0, 255).astype(np.uint8)
    cv2.imwrite(str(folder / "bgr8.png"), bgr)
    grey_sigma = 6.0 * float(np.sqrt(np.sum(np.square(GREY_WEIGHTS))))
    out["bgr8"] = (str(folder / "bgr8.png"), grey_sigma)
    bgra = np.concatenate([bgr, np.full((*clean.shape, 1), 255, np.uint8)], axis=2)
    cv2.imwrite(str(folder / "bgra8.png"), bgra)
    out["bgra8"] = (str(folder / "bgra8.png"), grey_sigma)
    g16 = np.clip(np.rint(257.0 * (clean + 4.0 * rng.standard_normal(clean.shape))), 0, 65535)
    cv2.imwrite(str(folder / "grey16.png"), g16.astype(np.uint16))
    out["grey16"] = (str(folder / "grey16.png"), 4.0)
    (folder / "junk.png").write_text("not an image", encoding="utf-8")
    out["junk"] = (str(folder / "junk.png"), 0.0)
    return out


def test_read_image_turns_bgr_into_rgb(tmp_path) -> None:  # type: ignore[no-untyped-def]
    bgr = np.zeros((8, 8, 3), np.uint8)
    bgr[..., 0], bgr[..., 2] = 200, 50  # blue 200, red 50
    cv2.imwrite(str(tmp_path / "c.png"), bgr)
    img = read_image(tmp_path / "c.png")
    assert img.layout == "bgr" and img.bit_depth == 8 and img.scale == 1.0
    assert img.pixels[0, 0, 0] == 50 and img.pixels[0, 0, 2] == 200


@pytest.mark.parametrize("key", ["grey8", "bgr8", "bgra8", "grey16"])
def test_cli_estimate_json(image_files: dict[str, tuple[str, float]], key: str) -> None:
    path, sigma = image_files[key]
    result = CliRunner().invoke(app, ["estimate", path, "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["estimator"] == "liu2013"
    assert isinstance(report["patches"], int) and report["patches"] > 0
    assert report["sigma"] == pytest.approx(sigma, rel=0.06)
    assert report["bit_depth"] == (16 if key == "grey16" else 8)


@pytest.mark.parametrize("name", ["immerkaer", "wavelet_mad", "chen2015"])
def test_cli_estimate_other_estimators(
    image_files: dict[str, tuple[str, float]], name: str
) -> None:
    path, sigma = image_files["grey8"]
    result = CliRunner().invoke(app, ["estimate", path, "--estimator", name, "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["estimator"] == name and report["sigma"] == pytest.approx(sigma, rel=0.15)


def test_cli_estimate_two_frame(image_files: dict[str, tuple[str, float]]) -> None:
    path, _ = image_files["bgr8"]
    other, _ = image_files["bgra8"]
    result = CliRunner().invoke(
        app, ["estimate", path, "--estimator", "two_frame", "--second", other, "--json"]
    )
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["sigma"] == pytest.approx(0.0, abs=1e-9)  # same pixels


def test_cli_estimate_table(image_files: dict[str, tuple[str, float]]) -> None:
    result = CliRunner().invoke(app, ["estimate", image_files["grey8"][0]])
    assert result.exit_code == 0 and "σ =" in result.output and "liu2013" in result.output


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["estimate", "/no/such/image.png"], "no such file"),
        (["estimate", "JUNK"], "cannot read it as an image"),
        (["estimate", "GREY", "--estimator", "two_frame"], "second frame"),
    ],
)
def test_cli_estimate_errors_one_line_exit_2(
    image_files: dict[str, tuple[str, float]],
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    match: str,
) -> None:
    args = [
        image_files["junk"][0] if a == "JUNK" else image_files["grey8"][0] if a == "GREY" else a
        for a in args
    ]
    with pytest.raises(SystemExit) as info:
        main(args)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("etsearch: error:")
    assert pytest.importorskip("re").search(match, err)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--estimator", "bogus"], "'bogus' is not one of 'liu2013', 'immerkaer'"),
        (["--channel", "cyan"], "'cyan' is not one of 'grey', 'red', 'green', 'blue'"),
    ],
)
def test_cli_estimate_unknown_choices_are_usage_errors(
    image_files: dict[str, tuple[str, float]],
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    match: str,
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["estimate", image_files["grey8"][0], *args])
    assert info.value.code == 2
    assert match in capsys.readouterr().err


# --- liu2013's texture strength and patch means from the image: the patch matrix's numbers --


def _reference_texture_strength(patches: np.ndarray, d: int) -> np.ndarray:
    """ξ of each patch row from the patch matrix (the implementation before the batched one)."""
    y = patches.reshape(-1, d, d)
    gh, gv = np.diff(y, axis=2), np.diff(y, axis=1)
    return np.einsum("ijk,ijk->i", gh, gh) + np.einsum("ijk,ijk->i", gv, gv)


@pytest.mark.parametrize("shape", [(40, 57), (376, 672), (1080, 1920)])
def test_liu2013_texture_strength_is_the_patch_matrix_one(shape: tuple[int, int]) -> None:
    from etsearch.vision.noise._patches import grid_stride, patch_matrix

    img = noisy(smooth_image(shape), 4.0, 3)
    d = liu_module.PATCH_SIZE
    stride = grid_stride(img.shape, d, liu_module.MAX_PATCHES)
    patches = patch_matrix(img, d, stride)
    xi = liu_module._texture_strength(img, d, stride)
    np.testing.assert_allclose(xi, _reference_texture_strength(patches, d), rtol=1e-12)
    grid = liu_module._grid(img.shape, d, stride)
    means = window_sums(img, d, d, grid, stride).reshape(-1) / (d * d)
    np.testing.assert_allclose(means, patches.mean(axis=1), rtol=1e-12)


@pytest.mark.parametrize("height, width, stride", [(5, 4, 3), (4, 5, 1), (7, 7, 4), (1, 1, 2)])
def test_window_sums_are_sliding_window_sums(height: int, width: int, stride: int) -> None:
    from numpy.lib.stride_tricks import sliding_window_view

    values = np.random.default_rng(2).random((41, 58))
    ref = sliding_window_view(values, (height, width))[::stride, ::stride].sum(axis=(2, 3))
    np.testing.assert_allclose(window_sums(values, height, width, ref.shape, stride), ref)
    with pytest.raises(ValueError, match="does not fit"):
        window_sums(values, height, width, (ref.shape[0] + 1, ref.shape[1]), stride)


def test_grey_of_a_uint8_frame_is_the_weighted_sum_bit_for_bit() -> None:
    rgb = np.random.default_rng(4).integers(0, 256, size=(37, 53, 3), dtype=np.uint8)
    w = GREY_WEIGHTS
    f = rgb.astype(np.float64)
    expected = f[:, :, 0] * w[0] + f[:, :, 1] * w[1] + f[:, :, 2] * w[2]
    np.testing.assert_array_equal(to_channel(rgb, "grey"), expected)
    np.testing.assert_array_equal(to_channel(rgb.astype(np.float32), "grey"), expected)


def test_liu2013_threshold_is_scipy_stats_gamma_ppf() -> None:
    from scipy.stats import gamma

    for q, shape, scale in [(liu_module.CONFIDENCE, 12.5, 6.4), (0.5, 2.0, 1.0), (0.99, 24.5, 2.0)]:
        assert liu_module._gamma_ppf(q, shape, scale) == pytest.approx(
            gamma.ppf(q, a=shape, scale=scale), rel=1e-14
        )
