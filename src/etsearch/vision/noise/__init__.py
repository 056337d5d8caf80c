"""Single-image (and two-frame) estimators of the noise standard deviation of a camera frame.

Every estimator has the signature ``fn(image, second=None, *, channel="grey") -> NoiseEstimate``
and reports σ on the 0–255 scale of the chosen channel:

- ``liu2013`` (the default): weak-texture-patch PCA, Liu, Tanaka and Okutomi, TIP 2013.
- ``immerkaer``: difference-of-Laplacians mask, Immerkær, CVIU 1996.
- ``wavelet_mad``: MAD of the finest diagonal wavelet band (``skimage.restoration``).
- ``chen2015``: patch-covariance eigenvalues, mean = median split, Chen, Zhu and Heng, ICCV 2015.
- ``two_frame``: std(I₁ - I₂)/√2 of two frames of one pose.

See ``docs/noise.md`` for the accuracy and speed measured by ``etsearch bench noise``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import Channel, EstimatorName
from etsearch.errors import ImageError
from etsearch.threads import limited_threads
from etsearch.vision.noise._types import NoiseEstimate
from etsearch.vision.noise.channels import CHANNELS, GREY_WEIGHTS, to_channel
from etsearch.vision.noise.chen2015 import chen2015
from etsearch.vision.noise.immerkaer import immerkaer
from etsearch.vision.noise.io import ImageFile, read_image
from etsearch.vision.noise.liu2013 import liu2013
from etsearch.vision.noise.two_frame import two_frame
from etsearch.vision.noise.wavelet import wavelet_mad

__all__ = [
    "CHANNELS",
    "DEFAULT_ESTIMATOR",
    "ESTIMATORS",
    "ESTIMATOR_NAMES",
    "GREY_WEIGHTS",
    "Estimator",
    "ImageFile",
    "NoiseEstimate",
    "chen2015",
    "estimate_sigma",
    "immerkaer",
    "liu2013",
    "read_image",
    "to_channel",
    "two_frame",
    "wavelet_mad",
]

#: An estimator: ``fn(image, second=None, *, channel="grey") -> NoiseEstimate``.
Estimator = Callable[..., NoiseEstimate]

#: The estimators by name (:class:`~etsearch.choices.EstimatorName`), the default first.
ESTIMATORS: dict[EstimatorName, Estimator] = {
    EstimatorName.LIU2013: liu2013,
    EstimatorName.IMMERKAER: immerkaer,
    EstimatorName.WAVELET_MAD: wavelet_mad,
    EstimatorName.CHEN2015: chen2015,
    EstimatorName.TWO_FRAME: two_frame,
}

#: Names of :data:`ESTIMATORS`, the default first.
ESTIMATOR_NAMES: tuple[str, ...] = tuple(e.value for e in ESTIMATORS)

#: The estimator used when none is named.
DEFAULT_ESTIMATOR = EstimatorName.LIU2013


def estimate_sigma(
    image: NDArray[np.generic],
    estimator: EstimatorName | str = DEFAULT_ESTIMATOR,
    *,
    second: NDArray[np.generic] | None = None,
    channel: Channel = Channel.GREY,
) -> NoiseEstimate:
    """Estimate the noise σ of an image with a named estimator.

    Args:
        image: Grey (H, W) or RGB (H, W, 3, R-G-B order) image, uint8 or float on the 0–255
            scale.
        estimator: A key of :data:`ESTIMATORS`.
        second: A second frame of the same pose (needed by ``two_frame`` only).
        channel: ``"grey"`` (BT.709 luma, :data:`GREY_WEIGHTS`), ``"red"``, ``"green"`` or
            ``"blue"``.

    Returns:
        The estimate, σ on the 0–255 scale of the channel.

    Raises:
        ImageError: Unknown estimator or channel, a bad image, or a missing second frame.
    """
    if estimator not in ESTIMATORS:
        raise ImageError(
            f"estimator {estimator!r} is unknown; choose one of {', '.join(ESTIMATOR_NAMES)}"
        )
    # on the library's thread count (etsearch.threads): liu2013's PCA is BLAS work, and a second
    # OpenBLAS thread spins on a busy machine (0.22–9.7 s a 1080p frame instead of 55–65 ms)
    with limited_threads():
        return ESTIMATORS[EstimatorName(estimator)](image, second, channel=channel)
