"""Channel selection: the grey (BT.709 luma) or one colour channel of an image, as float64."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import Channel
from etsearch.errors import ImageError

__all__ = ["CHANNELS", "GREY_WEIGHTS", "as_image", "to_channel"]

#: Weights of R, G and B in the grey channel (ITU-R BT.709 luma, as ``skimage.color.rgb2gray``).
#: Independent noise of σ_c per colour channel gives σ_grey² = Σ_c w_c² σ_c² in the grey channel.
GREY_WEIGHTS: tuple[float, float, float] = (0.2125, 0.7154, 0.0721)

#: w_c · v for every 8-bit level v of each colour channel c, shape (3, 256).
_GREY_LEVELS = np.asarray(GREY_WEIGHTS)[:, None] * np.arange(256.0)[None, :]

#: The channels an estimate can be asked for (:class:`~etsearch.choices.Channel`).
CHANNELS: tuple[str, ...] = tuple(c.value for c in Channel)


def as_image(image: object, name: str = "image") -> NDArray[np.generic]:
    """Check that ``image`` is a 2-D grey or (H, W, 3) RGB array of real numbers.

    Args:
        image: The candidate image.
        name: The argument's name, used in the error message.

    Returns:
        The image as an ndarray (not copied when it already is one).

    Raises:
        ImageError: Wrong shape, a non-numeric dtype, or non-finite values.
    """
    arr = np.asarray(image)
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise ImageError(f"{name}: dtype {arr.dtype} is not supported; give uint8 or float")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 3)):
        raise ImageError(
            f"{name}: shape {arr.shape} is not supported; give (H, W) grey or (H, W, 3) RGB"
        )
    if np.issubdtype(arr.dtype, np.floating) and not np.isfinite(arr).all():
        raise ImageError(f"{name}: contains NaN or infinite values")
    return arr


def to_channel(image: object, channel: Channel = Channel.GREY) -> NDArray[np.float64]:
    """One channel of an image, as float64 on the image's own 0–255 scale.

    Args:
        image: Grey image, shape (H, W), or RGB image (R, G, B order, as MuJoCo renders; convert
            OpenCV's BGR first), shape (H, W, 3); uint8, or float on the 0–255 scale.
        channel: ``"grey"`` (0.2125 R + 0.7154 G + 0.0721 B, :data:`GREY_WEIGHTS`, no rounding),
            ``"red"``, ``"green"`` or ``"blue"``. A grey image has only ``"grey"``.

    Returns:
        The channel, shape (H, W), float64 (a new array).

    Raises:
        ImageError: Unknown channel, a colour channel of a grey image, or a bad image.
    """
    if channel not in CHANNELS:
        raise ImageError(f"channel {channel!r} is unknown; choose one of {', '.join(CHANNELS)}")
    arr = as_image(image)
    if arr.ndim == 2:
        if channel != Channel.GREY:
            raise ImageError(
                f"channel {channel!r} needs an (H, W, 3) RGB image; a grey image has only 'grey'"
            )
        return arr.astype(np.float64)  # a copy, always
    if channel == Channel.GREY:
        w = np.asarray(GREY_WEIGHTS)
        if arr.dtype == np.uint8:
            # the same products and sums, looked up per level: a third less time at 1080p
            levels = arr.astype(np.uint8, copy=False)
            out: NDArray[np.float64] = np.take(_GREY_LEVELS[0], levels[:, :, 0])
            out += np.take(_GREY_LEVELS[1], levels[:, :, 1])
            out += np.take(_GREY_LEVELS[2], levels[:, :, 2])
            return out
        rgb = arr.astype(np.float64, copy=False)
        return rgb[:, :, 0] * w[0] + rgb[:, :, 1] * w[1] + rgb[:, :, 2] * w[2]
    return arr[:, :, CHANNELS.index(channel) - 1].astype(np.float64)
