"""Patch-eigenvalue noise estimation of Chen, Zhu and Heng (2015).

G. Chen, F. Zhu and P. A. Heng, "An efficient statistical method for image noise level
estimation", IEEE International Conference on Computer Vision (ICCV), 477-485, 2015.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import Channel, EstimatorName
from etsearch.vision.noise._patches import check_size, covariance, grid_stride, patch_matrix
from etsearch.vision.noise._types import NoiseEstimate
from etsearch.vision.noise.channels import to_channel

__all__ = ["chen2015", "noise_eigenvalue_mean"]

#: Patch side, in [px] (the paper's 8 × 8).
PATCH_SIZE = 8
#: Most patches sampled (the grid is thinned to a stride above this); bounds the memory.
MAX_PATCHES = 131_072


def noise_eigenvalue_mean(eigenvalues: NDArray[np.floating]) -> float:
    """σ² from patch-covariance eigenvalues: the mean of the noise eigenvalues.

    The paper's criterion: drop the largest eigenvalues (the image's own structure) one by one
    until the mean τ of the remaining ones is also their median, that is, until as many of them
    lie above τ as below it; τ is then σ². Evaluated for every split at once.

    Args:
        eigenvalues: Eigenvalues of a covariance, shape (r,), any order.

    Returns:
        τ, clipped at 0, in the squared units of the image.
    """
    lam = np.sort(np.asarray(eigenvalues, dtype=np.float64))[::-1]  # descending
    r = lam.size
    tail_sums = np.cumsum(lam[::-1])[::-1]  # sum of lam[i:]
    tau = tail_sums / np.arange(r, 0, -1)  # mean of lam[i:]
    keep = np.arange(r)[None, :] >= np.arange(r)[:, None]  # row i: the eigenvalues lam[i:]
    above = np.sum(keep & (lam[None, :] > tau[:, None]), axis=1)
    below = np.sum(keep & (lam[None, :] < tau[:, None]), axis=1)
    split = np.flatnonzero(above >= below)
    value = tau[split[0]] if split.size else lam[-1]
    return max(float(value), 0.0)


def chen2015(
    image: NDArray[np.generic],
    second: NDArray[np.generic] | None = None,
    *,
    channel: Channel = Channel.GREY,
) -> NoiseEstimate:
    """Noise σ from the eigenvalues of the patch covariance (Chen, Zhu and Heng 2015).

    The 8 × 8 patches of the channel (on a grid thinned to a stride for large images, at most
    :data:`MAX_PATCHES`) give a 64 × 64 covariance; a clean image lies close to a
    low-dimensional subspace, so its small eigenvalues are those of the noise alone. σ² is the
    mean of the eigenvalues that remain when the mean and the median of the smallest ones
    agree (:func:`noise_eigenvalue_mean`). One channel at a time: the chosen one.

    Args:
        image: Grey (H, W) or RGB (H, W, 3) image, uint8 or float on the 0–255 scale.
        second: Unused (single-image estimator); accepted for the common signature.
        channel: ``"grey"``, ``"red"``, ``"green"`` or ``"blue"``.

    Returns:
        The estimate; ``patches`` is the number of patches in the covariance.

    Raises:
        ImageError: A bad image or channel, or an image smaller than 9 × 9 px.
    """
    del second
    img = to_channel(image, channel)
    d = PATCH_SIZE
    check_size(img, d, EstimatorName.CHEN2015)
    stride = grid_stride(img.shape, d, MAX_PATCHES)
    patches = patch_matrix(img, d, stride)
    sigma2 = noise_eigenvalue_mean(np.linalg.eigvalsh(covariance(patches)))
    return NoiseEstimate(
        float(np.sqrt(sigma2)), EstimatorName.CHEN2015, channel, int(patches.shape[0])
    )
