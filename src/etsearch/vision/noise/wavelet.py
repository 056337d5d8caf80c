"""Wavelet-domain median-absolute-deviation noise estimation (Donoho and Johnstone 1994).

Delegates to :func:`skimage.restoration.estimate_sigma`: σ = median(|d|) / 0.6745 over the
finest diagonal (HH) Daubechies-3 wavelet coefficients d. D. L. Donoho and I. M. Johnstone,
"Ideal spatial adaptation by wavelet shrinkage", Biometrika 81(3), 425-455, 1994.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import Channel, EstimatorName
from etsearch.vision.noise._patches import check_size
from etsearch.vision.noise._types import NoiseEstimate
from etsearch.vision.noise.channels import to_channel

__all__ = ["wavelet_mad"]


def wavelet_mad(
    image: NDArray[np.generic],
    second: NDArray[np.generic] | None = None,
    *,
    channel: Channel = Channel.GREY,
) -> NoiseEstimate:
    """Noise σ from the MAD of the finest diagonal wavelet band (``skimage``'s estimator).

    Args:
        image: Grey (H, W) or RGB (H, W, 3) image, uint8 or float on the 0–255 scale.
        second: Unused (single-image estimator); accepted for the common signature.
        channel: ``"grey"``, ``"red"``, ``"green"`` or ``"blue"``.

    Returns:
        The estimate (``patches`` is ``None``), on the 0–255 scale (the estimator is linear in
        the image, so the channel is passed on that scale).

    Raises:
        ImageError: A bad image or channel, or an image smaller than 8 × 8 px.
    """
    from skimage.restoration import estimate_sigma

    del second
    img = to_channel(image, channel)
    check_size(img, 7, EstimatorName.WAVELET_MAD)
    sigma = float(estimate_sigma(img, channel_axis=None))
    return NoiseEstimate(sigma, EstimatorName.WAVELET_MAD, channel, None)
