"""Two-frame noise estimation: the spread of the difference of two frames of one static view."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import Channel, EstimatorName
from etsearch.errors import ImageError
from etsearch.vision.noise._types import NoiseEstimate
from etsearch.vision.noise.channels import to_channel

__all__ = ["two_frame"]


def two_frame(
    image: NDArray[np.generic],
    second: NDArray[np.generic] | None = None,
    *,
    channel: Channel = Channel.GREY,
) -> NoiseEstimate:
    """Noise σ = std(I₁ - I₂) / √2 from two frames taken from the same pose.

    The scene cancels in the difference, and two independent draws of noise σ differ by noise
    of σ √2. It is the reference the single-image estimators are checked against on the cell
    (no texture bias), at the price of a second exposure.

    Args:
        image: First frame, grey (H, W) or RGB (H, W, 3), uint8 or float on the 0–255 scale.
        second: Second frame of the same pose, same shape as ``image``.
        channel: ``"grey"``, ``"red"``, ``"green"`` or ``"blue"``.

    Returns:
        The estimate (``patches`` is ``None``).

    Raises:
        ImageError: ``second`` is missing or of another shape, or a bad image or channel.
    """
    if second is None:
        raise ImageError(
            "second: two_frame needs a second frame of the same pose (second=..., or --second)"
        )
    a = to_channel(image, channel)
    b = to_channel(second, channel)
    if a.shape != b.shape:
        raise ImageError(f"second: shape {b.shape} differs from the first frame's {a.shape}")
    if a.size < 2:
        raise ImageError(f"image of shape {a.shape} is too small for two_frame")
    sigma = float(np.std(a - b, ddof=1)) / math.sqrt(2.0)
    return NoiseEstimate(sigma, EstimatorName.TWO_FRAME, channel, None)
