"""Saturation of a frame: the share of pixels clipped at full scale, over the frame or a region.

A pixel counts as saturated when any of its colour channels is at the largest digital number
(255 on an 8-bit frame). Clipped pixels carry no information about the scene (and no noise), so
a marker region with many of them gives a biased centre and a noise estimate that is too low.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from etsearch.errors import ImageError

__all__ = ["saturated_fraction"]


def saturated_fraction(
    frame: ArrayLike,
    window: tuple[int, int, int, int] | None = None,
    *,
    full_scale: float = 255.0,
) -> float:
    """Fraction of pixels with a channel at ``full_scale``, in [0, 1].

    Args:
        frame: An RGB frame, shape (H, W, 3) (or a grey one, (H, W)), on the scale of
            ``full_scale``.
        window: (row0, row1, col0, col1) in [px], clipped to the frame; the whole frame when
            None. A window wholly outside the frame gives NaN.
        full_scale: The largest value, e.g. 255 for 8 bit.
    """
    img = np.asarray(frame)
    if img.ndim not in (2, 3):
        raise ImageError(f"a frame must be (H, W) or (H, W, 3); got shape {img.shape}")
    if window is not None:
        h, w = img.shape[:2]
        r0, r1, c0, c1 = (int(v) for v in window)
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, h), min(c1, w)
        if r1 <= r0 or c1 <= c0:
            return float("nan")
        img = img[r0:r1, c0:c1]
    clipped = np.asarray(img >= full_scale)
    per_pixel = clipped.any(axis=-1) if clipped.ndim == 3 else clipped
    return float(np.mean(per_pixel))
