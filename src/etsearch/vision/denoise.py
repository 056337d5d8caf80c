"""Section 2 of the paper: denoising one noisy frame against averaging N frames (Figures 2–4).

A clean greyscale image is polluted with white Gaussian noise at a given SNR, then

* a spatial filter (Gaussian, eq. (1)),
* wavelet thresholding (BayesShrink and VisuShrink, soft thresholds),
* averaging N independent noisy frames (eqs. (2)–(3): the noise σ falls as 1/√N)

each produce an estimate of the clean image. Every estimate is scored by PSNR and SSIM against
the clean image, and by how much of the clean image's high-frequency power it keeps.

Conventions:

* Intensities are fractions of full scale: 8-bit images are divided by 255, 16-bit ones by
  65 535, so the clean image lies in [0, 1] and PSNR and SSIM use ``data_range = 1``. Noisy
  frames are not clipped (MATLAB's ``awgn`` does not clip either): clipping would bias the
  noise, and an average of clipped frames would not converge to the clean image.
* **SNR** (the paper does not define it; its Figure 2 was made in MATLAB) is the ratio of mean
  powers, ``SNR_dB = 10·log10(mean(x²) / σ²)``, where ``x`` is the clean image and ``σ²`` the
  noise variance. This is MATLAB's ``awgn(x, snr, 'measured')`` and the physical definition of a
  signal-to-noise power ratio. The variance-based ``10·log10(var(x) / σ²)``, common in image
  processing, is available as ``snr_definition="variance"``; for ``skimage.data.camera`` at
  5 dB it gives σ = 0.162 instead of 0.328.
* Spatial frequencies are in [cycles/pixel]; Nyquist is 0.5. The power spectrum of an image
  ``x`` of shape (h, w) is ``|FFT2(x)|² / (h·w)`` in [(full scale)²], so white noise of variance
  σ² has a flat expected spectrum equal to σ² (Parseval).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.errors import DenoiseError
from etsearch.vision.denoise_figures import (
    plot_images,
    plot_spectra_averaging,
    plot_spectra_methods,
    write_figures,
)
from etsearch.vision.spectra import (
    HF_BAND,
    band_mask,
    hf_power_ratio,
    hf_transfer,
    radial_power_spectrum,
)

__all__ = [
    "DEFAULT_GAUSSIAN_SIGMA_PX",
    "DEFAULT_N_FRAMES",
    "DEFAULT_SNR_DB",
    "DEFAULT_WAVELET",
    "HF_BAND",
    "SNR_DB_RANGE",
    "DenoiseError",
    "DenoiseResult",
    "MethodResult",
    "average_noisy_frames",
    "compare_denoising",
    "default_image",
    "hf_power_ratio",
    "hf_transfer",
    "load_image",
    "noise_sigma",
    "plot_images",
    "plot_spectra_averaging",
    "plot_spectra_methods",
    "radial_power_spectrum",
    "write_figures",
]

FloatArray = NDArray[np.float64]
SnrDefinition = Literal["power", "variance"]

#: The paper's SNR of the added noise, in [dB].
DEFAULT_SNR_DB = 5.0
#: Frame counts averaged in Figure 3; the paper's Figure 2 shows the last.
DEFAULT_N_FRAMES: tuple[int, ...] = (10, 100, 1000)
#: Standard deviation of the Gaussian filter's kernel, in [px]. The paper gives none; for
#: ``skimage.data.camera`` at 5 dB the PSNR-optimal value is about 2.5 px (see docs/denoise.md).
DEFAULT_GAUSSIAN_SIGMA_PX = 2.0
#: Wavelet of the thresholding filters: MATLAB ``wdenoise``'s default (the paper used MATLAB).
#: scikit-image's default, Haar (``"db1"``), leaves visible blocks at this noise level.
DEFAULT_WAVELET = "sym4"
#: SNRs accepted, in [dB]. Below -20 dB the image is invisible under the noise; above 60 dB the
#: noise is below an 8-bit quantisation step.
SNR_DB_RANGE: tuple[float, float] = (-20.0, 60.0)
#: Largest number of frames :func:`average_noisy_frames` accepts.
MAX_FRAMES = 1_000_000
#: Smallest image side, in [px] (SSIM's 7-px window and a non-empty high-frequency band).
MIN_SIDE_PX = 16

#: Display labels of the methods, in the order of the figures and the table.
_LABELS = {
    "noisy": "noisy",
    "gaussian": "Gaussian filter",
    "wavelet_bayes": "wavelet, BayesShrink",
    "wavelet_visu": "wavelet, VisuShrink",
}


# --------------------------------------------------------------------------- images and noise


def _as_image(image: ArrayLike, what: str = "image") -> FloatArray:
    """A greyscale image as float64 fractions of full scale, validated."""
    arr = np.asarray(image)
    if arr.ndim != 2:
        raise DenoiseError(
            f"{what}: need a greyscale image of shape (h, w), got shape {arr.shape}",
            argument="IMAGE",
        )
    if min(arr.shape) < MIN_SIDE_PX:
        raise DenoiseError(
            f"{what}: shape {arr.shape} is too small; need at least {MIN_SIDE_PX}×{MIN_SIDE_PX} px",
            argument="IMAGE",
        )
    if arr.dtype == np.uint8:
        return arr.astype(np.float64) / 255.0
    if arr.dtype == np.uint16:
        return arr.astype(np.float64) / 65535.0
    if arr.dtype.kind != "f":
        raise DenoiseError(
            f"{what}: dtype {arr.dtype} is not supported; use uint8, uint16 or float in [0, 1]",
            argument="IMAGE",
        )
    out = arr.astype(np.float64)
    if not np.all(np.isfinite(out)):
        raise DenoiseError(f"{what}: contains NaN or infinite values", argument="IMAGE")
    if out.min() < 0.0 or out.max() > 1.0:
        raise DenoiseError(
            f"{what}: float intensities must lie in [0, 1] (fractions of full scale), got "
            f"[{out.min():.4g}, {out.max():.4g}]",
            argument="IMAGE",
        )
    return out


def load_image(path: str | Path) -> FloatArray:
    """Read an image file as greyscale with OpenCV.

    Colour files are converted to grey by OpenCV; 16-bit files keep their depth.

    Args:
        path: Image file (any format OpenCV reads: PNG, JPEG, TIFF, ...).

    Returns:
        The image, shape (h, w), float64 fractions of full scale in [0, 1].

    Raises:
        DenoiseError: The file is missing, is not an image OpenCV can decode, or is too small.
    """
    import cv2

    p = Path(path)
    if not p.exists():
        raise DenoiseError(f"IMAGE {str(p)!r}: no such file", argument="IMAGE")
    if not p.is_file():
        raise DenoiseError(f"IMAGE {str(p)!r}: is not a file", argument="IMAGE")
    try:
        raw = np.fromfile(p, dtype=np.uint8)
    except OSError as exc:
        raise DenoiseError(
            f"IMAGE {str(p)!r}: cannot be read ({exc.strerror or exc})", argument="IMAGE"
        ) from None
    img = cv2.imdecode(raw, cv2.IMREAD_GRAYSCALE | cv2.IMREAD_ANYDEPTH) if raw.size else None
    if img is None:
        raise DenoiseError(
            f"IMAGE {str(p)!r}: OpenCV cannot decode it as an image", argument="IMAGE"
        )
    return _as_image(img, what=f"IMAGE {str(p)!r}")


def default_image() -> tuple[FloatArray, str]:
    """The default test image, shipped with scikit-image (no download).

    Returns:
        ``(image, name)``: ``skimage.data.camera()``, shape (512, 512), as float64 fractions of
        full scale, and its name ``"skimage.data.camera"``.
    """
    from skimage import data

    return data.camera().astype(np.float64) / 255.0, "skimage.data.camera"


def _check_snr(snr_db: float) -> float:
    value = float(snr_db)
    lo, hi = SNR_DB_RANGE
    if not math.isfinite(value) or not lo <= value <= hi:
        raise DenoiseError(
            f"--snr-db = {snr_db!r} dB is outside the accepted range [{lo:g}, {hi:g}] dB",
            argument="--snr-db",
        )
    return value


def noise_sigma(image: ArrayLike, snr_db: float, *, definition: SnrDefinition = "power") -> float:
    """Standard deviation of white Gaussian noise that gives an image a given SNR.

    ``definition="power"`` (default): ``σ² = mean(x²) / 10^(SNR_dB/10)`` (mean signal power,
    MATLAB's ``awgn(x, snr, 'measured')``). ``definition="variance"``:
    ``σ² = var(x) / 10^(SNR_dB/10)``.

    Args:
        image: Clean image, shape (h, w): uint8, uint16, or float in [0, 1].
        snr_db: Signal-to-noise ratio, in [dB], within :data:`SNR_DB_RANGE`.
        definition: ``"power"`` or ``"variance"``.

    Returns:
        σ, in [full scale].

    Raises:
        DenoiseError: The SNR is out of range, the definition is unknown, or the image has no
            signal power (all black, or constant for the variance definition).
    """
    x = _as_image(image)
    snr = _check_snr(snr_db)
    if definition == "power":
        power = float(np.mean(x * x))
    elif definition == "variance":
        power = float(np.var(x))
    else:
        raise DenoiseError(
            f"definition = {definition!r}; choose 'power' or 'variance'", argument="definition"
        )
    if power <= 0.0:
        raise DenoiseError(
            f"image: its signal {definition} is 0, so no noise level gives an SNR of {snr:g} dB",
            argument="IMAGE",
        )
    return math.sqrt(power / 10.0 ** (snr / 10.0))


def _check_n_frames(n_frames: Sequence[int]) -> tuple[int, ...]:
    values = tuple(n_frames)
    bad = [
        n
        for n in values
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 1 <= n <= MAX_FRAMES
    ]
    if not values or bad:
        raise DenoiseError(
            f"n_frames = {values!r}: need one or more integers in [1, {MAX_FRAMES}]",
            argument="n_frames",
        )
    return tuple(sorted({int(n) for n in values}))


def average_noisy_frames(
    image: ArrayLike,
    sigma: float,
    n_frames: Sequence[int],
    *,
    rng: np.random.Generator,
    progress: Callable[[int, int], None] | None = None,
) -> dict[int, FloatArray]:
    """Average independent noisy frames of one image, with bounded memory.

    Frame ``i`` is ``image + σ·z_i`` with ``z_i`` standard normal, independent of every other
    frame. Frames are drawn one at a time into one buffer and added to a running sum, so memory
    is two images plus one per requested count, whatever the counts. The averages are nested:
    the average of N frames uses the first N frames of one sequence (each average is still an
    average of N independent frames, as in eq. (3)).

    Args:
        image: Clean image, shape (h, w): uint8, uint16, or float in [0, 1].
        sigma: Noise standard deviation, in [full scale], >= 0.
        n_frames: Frame counts N at which to report the average, each in [1, 1 000 000].
        rng: Source of the noise.
        progress: Called as ``progress(done, total)`` with frames drawn so far, at most about
            200 times, and once at the end.

    Returns:
        ``{N: average of N frames}``, each shape (h, w), float64, in increasing N.

    Raises:
        DenoiseError: ``sigma`` is negative or not finite, or a count is not a positive integer.
    """
    x = _as_image(image)
    counts = _check_n_frames(n_frames)
    s = float(sigma)
    if not math.isfinite(s) or s < 0.0:
        raise DenoiseError(f"sigma = {sigma!r}: need a finite value >= 0", argument="sigma")
    total = counts[-1]
    step = max(1, total // 200)
    wanted = set(counts)
    acc = np.zeros_like(x)
    frame = np.empty_like(x)
    out: dict[int, FloatArray] = {}
    for i in range(1, total + 1):
        rng.standard_normal(out=frame)
        frame *= s
        frame += x
        acc += frame
        if i in wanted:
            out[i] = acc / i
        if progress is not None and (i % step == 0 or i == total):
            progress(i, total)
    return out


# --------------------------------------------------------------------------- the comparison


@dataclass(frozen=True)
class MethodResult:
    """One estimate of the clean image and its scores.

    Attributes:
        name: Key in :attr:`DenoiseResult.methods` and ``denoise.json`` (``"gaussian"``,
            ``"wavelet_bayes"``, ``"wavelet_visu"``, ``"average_<N>"``, ``"noisy"``).
        label: Display name.
        image: The estimate, shape (h, w), in [full scale] (not clipped).
        psnr_db: PSNR against the clean image with ``data_range = 1``, in [dB].
        ssim: SSIM against the clean image with ``data_range = 1`` (dimensionless, <= 1).
        hf_power_ratio: :func:`hf_power_ratio` against the clean image.
        hf_transfer: :func:`hf_transfer` against the clean image.
        residual_std: Standard deviation of (estimate − clean image), in [full scale].
        power: Radially averaged power spectrum, shape (n//2,), in [(full scale)²], on
            :attr:`DenoiseResult.frequency`.
    """

    name: str
    label: str
    image: FloatArray = field(repr=False)
    psnr_db: float
    ssim: float
    hf_power_ratio: float
    hf_transfer: float
    residual_std: float
    power: FloatArray = field(repr=False)

    def to_dict(self) -> dict[str, float]:
        """The scores as plain JSON (no arrays)."""
        return {
            "psnr_db": self.psnr_db,
            "ssim": self.ssim,
            "hf_power_ratio": self.hf_power_ratio,
            "hf_transfer": self.hf_transfer,
            "residual_std": self.residual_std,
        }


@dataclass(frozen=True)
class DenoiseResult:
    """The section 2 comparison: :func:`compare_denoising`'s result.

    Attributes:
        image_name: Where the clean image came from (a path, or ``"skimage.data.camera"``).
        snr_db: SNR of the single noisy frame, in [dB].
        snr_definition: ``"power"`` or ``"variance"`` (see :func:`noise_sigma`).
        sigma: Noise standard deviation of every frame, in [full scale].
        seed: Seed of ``numpy.random.default_rng`` that drew all the noise.
        gaussian_sigma_px: Gaussian kernel's standard deviation, in [px].
        wavelet: Wavelet of the thresholding filters.
        wavelet_levels: Their decomposition levels.
        hf_band: Band of the high-frequency scores, in [cycles/pixel].
        n_frames: Averaged frame counts, increasing.
        original: Clean image, shape (h, w), in [0, 1].
        frequency: Ring centres of every spectrum, shape (n//2,), in [cycles/pixel].
        original_power: Clean image's radial power spectrum, shape (n//2,), in [(full scale)²].
        methods: Name → :class:`MethodResult`: ``noisy``, ``gaussian``, ``wavelet_bayes``,
            ``wavelet_visu``, then ``average_<N>`` for every N, in that order.
    """

    image_name: str
    snr_db: float
    snr_definition: str
    sigma: float
    seed: int
    gaussian_sigma_px: float
    wavelet: str
    wavelet_levels: int
    hf_band: tuple[float, float]
    n_frames: tuple[int, ...]
    original: FloatArray = field(repr=False)
    frequency: FloatArray = field(repr=False)
    original_power: FloatArray = field(repr=False)
    methods: Mapping[str, MethodResult] = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The ``denoise.json`` object.

        Keys: ``image``, ``snr_db``, ``sigma`` (in [full scale]), ``snr_definition``, ``seed``,
        ``shape``, ``gaussian_sigma_px``, ``wavelet``, ``wavelet_levels``,
        ``hf_band_cycles_per_px``, ``n_frames``, then one key per method name with ``psnr_db``,
        ``ssim``, ``hf_power_ratio``, ``hf_transfer`` and ``residual_std``.
        """
        out: dict[str, Any] = {
            "image": self.image_name,
            "snr_db": self.snr_db,
            "sigma": self.sigma,
            "snr_definition": self.snr_definition,
            "seed": self.seed,
            "shape": list(self.original.shape),
            "gaussian_sigma_px": self.gaussian_sigma_px,
            "wavelet": self.wavelet,
            "wavelet_levels": self.wavelet_levels,
            "hf_band_cycles_per_px": list(self.hf_band),
            "n_frames": list(self.n_frames),
        }
        for name, method in self.methods.items():
            out[name] = method.to_dict()
        return out

    def table_markdown(self) -> str:
        """The scores as a Markdown table, one row per method."""
        lines = [
            "| method | PSNR [dB] | SSIM | HF power ratio | HF transfer | residual σ |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for m in self.methods.values():
            lines.append(
                f"| {m.label} | {m.psnr_db:.2f} | {m.ssim:.3f} | {m.hf_power_ratio:.3f} | "
                f"{m.hf_transfer:.3f} | {m.residual_std:.4f} |"
            )
        return "\n".join(lines) + "\n"


def _score(
    name: str, label: str, estimate: FloatArray, clean: FloatArray, band: tuple[float, float]
) -> MethodResult:
    from skimage.metrics import peak_signal_noise_ratio, structural_similarity

    return MethodResult(
        name=name,
        label=label,
        image=estimate,
        psnr_db=float(peak_signal_noise_ratio(clean, estimate, data_range=1.0)),
        ssim=float(structural_similarity(clean, estimate, data_range=1.0)),
        hf_power_ratio=hf_power_ratio(estimate, clean, band=band),
        hf_transfer=hf_transfer(estimate, clean, band=band),
        residual_std=float(np.std(estimate - clean)),
        power=radial_power_spectrum(estimate)[1],
    )


def _check_filters(
    shape: tuple[int, ...],
    gaussian_sigma_px: float,
    wavelet: str,
    wavelet_levels: int | None,
    band: tuple[float, float],
) -> tuple[float, int]:
    """The Gaussian kernel's σ in [px] and the wavelet levels of :func:`compare_denoising`, checked.

    Raises:
        DenoiseError: σ not finite and > 0, a bad band, an unknown wavelet or levels out of range.
    """
    import pywt

    g = float(gaussian_sigma_px)
    if not math.isfinite(g) or g <= 0.0:
        raise DenoiseError(
            f"gaussian_sigma_px = {gaussian_sigma_px!r}: need a finite value > 0 px",
            argument="gaussian_sigma_px",
        )
    band_mask(shape, band)
    try:
        most = pywt.dwtn_max_level(shape, wavelet)
    except ValueError:
        raise DenoiseError(
            f"wavelet = {wavelet!r} is not a discrete wavelet PyWavelets knows "
            "(see pywt.wavelist(kind='discrete'))",
            argument="wavelet",
        ) from None
    levels = most if wavelet_levels is None else int(wavelet_levels)
    if not 1 <= levels <= most:
        raise DenoiseError(
            f"wavelet_levels = {wavelet_levels!r}: need 1 <= levels <= {most} for {wavelet!r} "
            f"on a {shape[0]}×{shape[1]} image",
            argument="wavelet_levels",
        )
    return g, levels


def _filtered(noisy: FloatArray, g: float, wavelet: str, levels: int) -> dict[str, FloatArray]:
    """The noisy frame and its Gaussian-filtered and wavelet-thresholded estimates, by method."""
    from scipy.ndimage import gaussian_filter
    from skimage.restoration import denoise_wavelet

    estimates: dict[str, FloatArray] = {
        "noisy": noisy,
        "gaussian": gaussian_filter(noisy, sigma=g, mode="reflect"),
    }
    for key, method in (("wavelet_bayes", "BayesShrink"), ("wavelet_visu", "VisuShrink")):
        estimates[key] = denoise_wavelet(
            noisy,
            wavelet=wavelet,
            mode="soft",
            wavelet_levels=levels,
            method=method,
            rescale_sigma=True,
        )
    return estimates


def compare_denoising(
    image: ArrayLike | None = None,
    *,
    snr_db: float = DEFAULT_SNR_DB,
    seed: int = 0,
    n_frames: Sequence[int] = DEFAULT_N_FRAMES,
    gaussian_sigma_px: float = DEFAULT_GAUSSIAN_SIGMA_PX,
    wavelet: str = DEFAULT_WAVELET,
    wavelet_levels: int | None = None,
    snr_definition: SnrDefinition = "power",
    band: tuple[float, float] = HF_BAND,
    image_name: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> DenoiseResult:
    """Run the comparison of section 2 (Figures 2–4) on one image.

    One noisy frame (clean image + white Gaussian noise of σ from :func:`noise_sigma`) is
    denoised by ``scipy.ndimage.gaussian_filter`` and by
    ``skimage.restoration.denoise_wavelet`` (BayesShrink and VisuShrink, soft thresholds, σ
    estimated from the frame, ``rescale_sigma=True``, all levels). Independently,
    ``max(n_frames)`` further noisy frames are averaged (:func:`average_noisy_frames`). Every
    estimate, and the noisy frame itself, is scored against the clean image.

    Args:
        image: Clean image, shape (h, w): uint8, uint16, or float in [0, 1]; default
            ``skimage.data.camera``.
        snr_db: SNR of every noisy frame, in [dB], within :data:`SNR_DB_RANGE`.
        seed: Seed of ``numpy.random.default_rng``; the noisy frame is drawn first, then the
            averaged frames.
        n_frames: Frame counts N to average.
        gaussian_sigma_px: Gaussian kernel's standard deviation, in [px], > 0.
        wavelet: PyWavelets name of the thresholding filters' wavelet.
        wavelet_levels: Decomposition levels; default the most the image allows
            (``pywt.dwtn_max_level``, as MATLAB's ``wdenoise2``). scikit-image's own default,
            three fewer, leaves much of the noise in the coarse approximation at this SNR.
        snr_definition: ``"power"`` (mean power, default) or ``"variance"``.
        band: High-frequency band of the HF scores, in [cycles/pixel].
        image_name: Name stored in the result; default ``"skimage.data.camera"`` for the default
            image, ``"array"`` otherwise.
        progress: Called as ``progress(done, total)`` while frames are averaged.

    Returns:
        The scores, estimates and spectra.

    Raises:
        DenoiseError: Any argument out of range (see :func:`noise_sigma`,
            :func:`average_noisy_frames`).
    """
    if image is None:
        clean, default_name = default_image()
    else:
        clean, default_name = _as_image(image), "array"
    name = image_name if image_name is not None else default_name
    sigma = noise_sigma(clean, snr_db, definition=snr_definition)
    counts = _check_n_frames(n_frames)
    g, levels = _check_filters(clean.shape, gaussian_sigma_px, wavelet, wavelet_levels, band)
    rng = np.random.default_rng(seed)
    noisy = clean + sigma * rng.standard_normal(clean.shape)
    estimates = _filtered(noisy, g, wavelet, levels)
    averages = average_noisy_frames(clean, sigma, counts, rng=rng, progress=progress)
    labels = dict(_LABELS)
    for n, avg in averages.items():
        estimates[f"average_{n}"] = avg
        labels[f"average_{n}"] = f"average of {n} frames"

    methods = {key: _score(key, labels[key], est, clean, band) for key, est in estimates.items()}
    frequency, original_power = radial_power_spectrum(clean)
    return DenoiseResult(
        image_name=name,
        snr_db=float(snr_db),
        snr_definition=snr_definition,
        sigma=sigma,
        seed=int(seed),
        gaussian_sigma_px=g,
        wavelet=wavelet,
        wavelet_levels=levels,
        hf_band=(float(band[0]), float(band[1])),
        n_frames=counts,
        original=clean,
        frequency=frequency,
        original_power=original_power,
        methods=MappingProxyType(methods),
    )
