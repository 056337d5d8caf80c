"""Patch sampling shared by the patch-based estimators: a strided grid, bounded in memory."""

from __future__ import annotations

import math

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from etsearch.choices import EstimatorName
from etsearch.errors import ImageError

__all__ = ["check_size", "covariance", "grid_stride", "patch_matrix", "window_sums"]

FloatArray = NDArray[np.float64]


def check_size(img: FloatArray, size: int, estimator: EstimatorName) -> None:
    """Raise :class:`ImageError` when ``img`` has no room for one ``size`` × ``size`` patch."""
    if img.shape[0] < size + 1 or img.shape[1] < size + 1:
        raise ImageError(
            f"image of shape {img.shape[:2]} is too small for {estimator}: it needs at least "
            f"{size + 1} × {size + 1} px"
        )


def grid_stride(shape: tuple[int, ...], size: int, max_patches: int) -> int:
    """The smallest patch stride, in [px], that keeps the patch count at most ``max_patches``."""
    rows, cols = shape[0] - size + 1, shape[1] - size + 1
    stride = max(1, math.floor(math.sqrt(rows * cols / max_patches)))
    while math.ceil(rows / stride) * math.ceil(cols / stride) > max_patches:
        stride += 1
    return stride


def patch_matrix(img: FloatArray, size: int, stride: int) -> FloatArray:
    """Every ``size`` × ``size`` patch whose corner lies on a grid of pitch ``stride``.

    Args:
        img: The image, shape (H, W).
        size: Patch side, in [px].
        stride: Grid pitch, in [px].

    Returns:
        The patches as rows, shape (n, size²), row-major inside each patch (a new array).
    """
    windows = sliding_window_view(img, (size, size))[::stride, ::stride]
    return windows.reshape(-1, size * size)


def window_sums(
    values: FloatArray, height: int, width: int, grid: tuple[int, int], stride: int
) -> FloatArray:
    """The sum of ``values`` over the ``height`` × ``width`` window at every patch-grid corner.

    The same windows as ``sliding_window_view(values, (height, width))[::stride, ::stride]``
    summed over each window, but as separable sums of strided slices: ``height + width`` whole-
    array additions instead of a reduction over tiny axes (ten times faster at 1080p).

    Args:
        values: Per-pixel values, shape (H, W).
        height: Window rows, in [px].
        width: Window columns, in [px].
        grid: The patch grid's shape (rows, cols) (the corners ``(i·stride, j·stride)``).
        stride: Grid pitch, in [px].

    Returns:
        The window sums, shape ``grid``, float64.
    """
    rows, cols = grid
    span_r, span_c = (rows - 1) * stride + 1, (cols - 1) * stride + 1
    if span_r + height - 1 > values.shape[0] or span_c + width - 1 > values.shape[1]:
        raise ValueError(
            f"a {rows} × {cols} grid of {height} × {width} windows at stride {stride} "
            f"does not fit an array of shape {values.shape}"
        )
    across = np.zeros((values.shape[0], cols), dtype=np.float64)
    for c in range(width):
        across += values[:, c : c + span_c : stride]
    out = np.zeros((rows, cols), dtype=np.float64)
    for r in range(height):
        out += across[r : r + span_r : stride]
    return out


def covariance(patches: FloatArray) -> FloatArray:
    """Sample covariance of patch rows, shape (m, m), by sums of products (no centred copy)."""
    n = patches.shape[0]
    mean = patches.mean(axis=0)
    gram = patches.T @ patches
    return (gram - n * np.outer(mean, mean)) / (n - 1)
