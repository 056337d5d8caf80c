"""Power spectra of images: the radially averaged spectrum and high-frequency scores (section 2).

Spatial frequencies are in [cycles/pixel]; Nyquist is 0.5. The power spectrum of an image ``x``
of shape (h, w) is ``|FFT2(x)|² / (h·w)`` in [(full scale)²], so white noise of variance σ² has
a flat expected spectrum equal to σ² (Parseval).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.errors import DenoiseError

__all__ = ["HF_BAND", "band_mask", "hf_power_ratio", "hf_transfer", "radial_power_spectrum"]

FloatArray = NDArray[np.float64]

#: High-frequency band of :func:`hf_power_ratio`, in [cycles/pixel]: the upper half up to Nyquist.
HF_BAND: tuple[float, float] = (0.25, 0.5)


def _power(image: FloatArray) -> FloatArray:
    """``|FFT2(x)|² / (h·w)``, shape (h, w), in [(full scale)²]."""
    f = np.fft.fft2(image)
    return (f.real**2 + f.imag**2) / image.size


def _radius(shape: tuple[int, ...]) -> FloatArray:
    """Radial spatial frequency of every FFT bin, shape ``shape``, in [cycles/pixel]."""
    fy = np.fft.fftfreq(shape[0])
    fx = np.fft.fftfreq(shape[1])
    return np.hypot(fy[:, None], fx[None, :])


def radial_power_spectrum(image: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Radially averaged power spectrum of an image, DC excluded, up to Nyquist.

    The FFT bins are grouped into rings of width ``1/n`` cycles/pixel (``n`` the shorter side)
    and the power ``|FFT2(x)|² / (h·w)`` is averaged in each ring.

    Args:
        image: Image, shape (h, w), in [full scale] (any real values; noisy frames may leave
            [0, 1]).

    Returns:
        ``(frequency, power)``: ring centres ``k/n`` for ``k = 1 … n//2``, shape (n//2,), in
        [cycles/pixel]; and mean power in each ring, shape (n//2,), in [(full scale)²].
    """
    x = np.asarray(image, dtype=np.float64)
    n = min(x.shape)
    ring = np.rint(_radius(x.shape) * n).astype(np.int64).ravel()
    keep = (ring >= 1) & (ring <= n // 2)
    sums = np.bincount(ring[keep], weights=_power(x).ravel()[keep], minlength=n // 2 + 1)
    counts = np.bincount(ring[keep], minlength=n // 2 + 1)
    k = np.arange(1, n // 2 + 1)
    return k / n, sums[1:] / counts[1:]


def band_mask(shape: tuple[int, ...], band: tuple[float, float]) -> NDArray[np.bool_]:
    """The FFT bins of an image of ``shape`` whose radial frequency lies in ``band``.

    Raises:
        DenoiseError: ``band`` is not 0 < low < high <= 0.707 cycles/pixel.
    """
    lo, hi = float(band[0]), float(band[1])
    if not 0.0 < lo < hi <= 0.5 * math.sqrt(2.0):
        raise DenoiseError(
            f"band = {band!r}: need 0 < low < high <= 0.707 cycles/pixel", argument="band"
        )
    r = _radius(shape)
    return (r >= lo) & (r <= hi)


def _check_pair(image: ArrayLike, reference: ArrayLike) -> tuple[FloatArray, FloatArray]:
    x = np.asarray(image, dtype=np.float64)
    ref = np.asarray(reference, dtype=np.float64)
    if x.shape != ref.shape or x.ndim != 2:
        raise DenoiseError(
            f"image shape {x.shape} and reference shape {ref.shape} must be the same (h, w)",
            argument="image",
        )
    return x, ref


def hf_power_ratio(
    image: ArrayLike, reference: ArrayLike, *, band: tuple[float, float] = HF_BAND
) -> float:
    """High-frequency power of an image relative to a reference (the clean image).

    ``Σ_band |X|² / Σ_band |X_ref|²`` over the FFT bins whose radial frequency lies in ``band``.
    Below 1, the image has lost high-frequency power (a filter has blurred it); above 1, it
    carries extra power there (residual noise). An average of N frames has the expected ratio
    ``1 + σ²/(N·P_ref)``, where ``P_ref`` is the reference's mean power per bin in the band.

    Args:
        image: Image, shape (h, w), in [full scale].
        reference: Clean image, shape (h, w), in [full scale].
        band: ``(low, high)`` radial frequencies, in [cycles/pixel].

    Returns:
        The ratio (dimensionless, >= 0).
    """
    x, ref = _check_pair(image, reference)
    mask = band_mask(x.shape, band)
    return float(_power(x)[mask].sum() / _power(ref)[mask].sum())


def hf_transfer(
    image: ArrayLike, reference: ArrayLike, *, band: tuple[float, float] = HF_BAND
) -> float:
    """Fraction of a reference's high-frequency content that an image reproduces.

    ``Re Σ_band X·conj(X_ref) / Σ_band |X_ref|²``: the projection of the image's spectrum onto
    the reference's in the band. Noise that is independent of the reference averages out of it,
    so it separates kept detail from residual noise, which :func:`hf_power_ratio` cannot: an
    unbiased estimate (averaging) gives about 1, a blur gives the kernel's gain in the band.

    Args:
        image: Image, shape (h, w), in [full scale].
        reference: Clean image, shape (h, w), in [full scale].
        band: ``(low, high)`` radial frequencies, in [cycles/pixel].

    Returns:
        The fraction (dimensionless; 1 is perfect transfer).
    """
    x, ref = _check_pair(image, reference)
    mask = band_mask(x.shape, band)
    fx = np.fft.fft2(x)[mask]
    fr = np.fft.fft2(ref)[mask]
    return float(np.real(np.sum(fx * np.conj(fr))) / np.sum(fr.real**2 + fr.imag**2))
