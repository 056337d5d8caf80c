"""Laplacian-difference noise estimation of Immerkær (1996).

J. Immerkær, "Fast noise variance estimation", Computer Vision and Image Understanding 64(2),
300-302, 1996.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import Channel, EstimatorName
from etsearch.vision.noise._patches import check_size
from etsearch.vision.noise._types import NoiseEstimate
from etsearch.vision.noise.channels import to_channel

__all__ = ["immerkaer"]


#: Smallest image side immerkaer accepts, in [px] (the patch estimators' minimum too).
MIN_SIDE = 6


def immerkaer(
    image: NDArray[np.generic],
    second: NDArray[np.generic] | None = None,
    *,
    channel: Channel = Channel.GREY,
) -> NoiseEstimate:
    """Noise σ from the mean absolute response to Immerkær's difference-of-Laplacians mask.

    The 3 × 3 mask M = [[1, -2, 1], [-2, 4, -2], [1, -2, 1]] (the difference of two Laplacian
    approximations) cancels a locally linear image, and for white noise σ its response has
    variance 36 σ². The estimate is σ = √(π/2) · Σ|I ∗ M| / (6 (W - 2)(H - 2)), summed over the
    valid region only (no padding), the paper's eq. (5).

    Args:
        image: Grey (H, W) or RGB (H, W, 3) image, uint8 or float on the 0–255 scale.
        second: Unused (single-image estimator); accepted for the common signature.
        channel: ``"grey"``, ``"red"``, ``"green"`` or ``"blue"``.

    Returns:
        The estimate (``patches`` is ``None``).

    Raises:
        ImageError: A bad image or channel, or an image smaller than 6 × 6 px
            (:data:`MIN_SIDE`; 16 mask responses).
    """
    del second
    img = to_channel(image, channel)
    # At least 6 × 6 px, as the patch estimators: a 3 × 3 image has one response, no estimate.
    check_size(img, MIN_SIDE - 1, EstimatorName.IMMERKAER)
    # M is separable: [1, -2, 1]ᵀ [1, -2, 1].
    rows = img[:-2, :] - 2.0 * img[1:-1, :] + img[2:, :]
    response = rows[:, :-2] - 2.0 * rows[:, 1:-1] + rows[:, 2:]
    h, w = img.shape
    sigma = math.sqrt(math.pi / 2.0) * float(np.abs(response).sum()) / (6.0 * (w - 2) * (h - 2))
    return NoiseEstimate(sigma, EstimatorName.IMMERKAER, channel, None)
