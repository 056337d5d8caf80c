"""Weak-texture-patch PCA noise estimation of Liu, Tanaka and Okutomi (2013).

X. Liu, M. Tanaka and M. Okutomi, "Single-image noise level estimation for blind denoising",
IEEE Transactions on Image Processing 22(12), 5226-5237, 2013.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import Channel, EstimatorName
from etsearch.vision.noise._patches import check_size, grid_stride, patch_matrix, window_sums
from etsearch.vision.noise._types import NoiseEstimate
from etsearch.vision.noise.channels import as_image, to_channel

__all__ = ["liu2013"]

#: Patch side d, in [px]. The paper uses 7; 5 halves the small-sample bias of the smallest
#: eigenvalue and measured better on the testbed's renders and on brick, grass and gravel.
PATCH_SIZE = 5
#: Confidence δ of the texture threshold. The paper's code uses 1 - 10⁻⁶; a lower δ lets fewer
#: textured patches in, and 1 - 3·10⁻⁴ measured best of {1 - 10⁻³, 1 - 3·10⁻⁴, 1 - 10⁻⁴, 1 - 10⁻⁶}
#: on the bench's textured images (docs/noise.md).
CONFIDENCE = 1.0 - 3e-4
#: Most re-selections of the weak-texture patches.
ITERATIONS = 5
#: Relative change of σ² below which the iteration stops.
TOLERANCE = 1e-4
#: Most patches sampled (the grid is thinned to a stride above this): 2¹⁸ patches of 5 × 5,
#: 52 MB of float64, whatever the image size (a 1920 × 1080 frame gets a stride of 3 px).
MAX_PATCHES = 262_144
#: Clipping guard: on an integer image that reaches 0 or its maximum, a patch whose mean lies
#: within CLIP_MARGIN σ of either limit is left out (clipping shrinks its noise).
CLIP_MARGIN = 2.0
#: Fewest patches (times N) a covariance is computed from.
MIN_PATCHES_PER_DIM = 4


class _Gram:
    """Sums and sums of products of patch rows, to get the covariance of any subset cheaply.

    The covariance of a subset comes from the sums over all patches minus those over the
    patches left out when that is the smaller set, so no step copies more than half the patches.
    """

    def __init__(self, patches: NDArray[np.float64]) -> None:
        self.patches = patches
        self.gram = patches.T @ patches
        self.total = patches.sum(axis=0)

    def lambda_min(self, selected: NDArray[np.bool_] | None) -> float:
        """Smallest eigenvalue of the selected patches' covariance, clipped at 0."""
        x = self.patches
        if selected is None:
            m, gram, total = x.shape[0], self.gram, self.total
        else:
            m = int(np.count_nonzero(selected))
            if 2 * m >= x.shape[0]:
                rest = x[~selected]
                gram, total = self.gram - rest.T @ rest, self.total - rest.sum(axis=0)
            else:
                chosen = x[selected]
                gram, total = chosen.T @ chosen, chosen.sum(axis=0)
        cov = (gram - np.outer(total, total) / m) / (m - 1)
        return max(float(np.linalg.eigvalsh(cov)[0]), 0.0)


def _texture_strength(img: NDArray[np.float64], d: int, stride: int) -> NDArray[np.float64]:
    """ξ = ‖D_h y‖² + ‖D_v y‖² of every d × d patch y of the grid (forward differences).

    Computed on the image, not on the patch matrix: the squared differences of neighbouring
    pixels are summed over each patch's d × (d - 1) and (d - 1) × d windows
    (:func:`~etsearch.vision.noise._patches.window_sums`), the same numbers as the differences
    inside each patch row, summed in another order.

    Args:
        img: The channel, shape (H, W).
        d: Patch side, in [px].
        stride: Patch-grid pitch, in [px].

    Returns:
        ξ per patch, shape (n,), in the order of :func:`patch_matrix`'s rows.
    """
    grid = _grid(img.shape, d, stride)
    gh = np.square(np.diff(img, axis=1))
    gv = np.square(np.diff(img, axis=0))
    xi = window_sums(gh, d, d - 1, grid, stride) + window_sums(gv, d - 1, d, grid, stride)
    return xi.reshape(-1)


def _gamma_ppf(q: float, shape: float, scale: float) -> float:
    """The q-quantile of Gamma(shape, scale): ``scipy.stats.gamma.ppf``'s own formula.

    ``scale · gammaincinv(shape, q)`` from ``scipy.special`` (0.2 s to import) instead of
    ``scipy.stats`` (over 1 s of CPU on a loaded 2-core machine, paid by a run's first estimate).
    """
    from scipy.special import gammaincinv

    return float(gammaincinv(shape, q)) * scale


def _grid(shape: tuple[int, ...], d: int, stride: int) -> tuple[int, int]:
    """The patch grid's shape (rows, cols) for d × d patches at ``stride`` on an (H, W) image."""
    return -(-(shape[0] - d + 1) // stride), -(-(shape[1] - d + 1) // stride)


def _clip_limit(image: NDArray[np.generic]) -> float | None:
    """The top of an integer image's range when the image reaches 0 or it, else ``None``."""
    if not np.issubdtype(image.dtype, np.integer):
        return None
    top = np.iinfo(image.dtype.type).max  # type: ignore[type-var]
    return float(top) if image.min() == 0 or image.max() == top else None


def liu2013(
    image: NDArray[np.generic],
    second: NDArray[np.generic] | None = None,
    *,
    channel: Channel = Channel.GREY,
) -> NoiseEstimate:
    """Noise σ from the weak-texture patches of one image (Liu, Tanaka and Okutomi 2013).

    The paper's method, vectorised. Every d × d patch y (N = d² pixels) of a grid gets its
    texture strength ξ = tr(G_yᵀ G_y) = ‖D_h y‖² + ‖D_v y‖², the energy of its horizontal and
    vertical forward differences. For a patch of pure noise σ, ξ is close to
    Gamma(N/2, 2σ² tr(D_hᵀD_h + D_vᵀD_v)/N), so the patches with ξ < τ = σ² F⁻¹(δ; N/2,
    2 tr(DᵀD)/N) are weak-texture patches at confidence δ. Starting from every patch, σ² is the
    smallest eigenvalue of the selected patches' covariance (``numpy.linalg.eigvalsh``), the
    threshold follows from it and the selection is repeated until σ² settles.

    Three additions, each measured by ``etsearch bench noise`` (``docs/noise.md``):

    - the patch grid is thinned to a stride on a large image (at most :data:`MAX_PATCHES`,
      the paper's decimation), and the covariance of a selection comes from sums of products
      over the patches, so the memory stays bounded;
    - finite-sample correction: the smallest eigenvalue of the covariance of m samples sits
      near the lower Marchenko-Pastur edge σ² (1 - √(N/m))², below σ²; it is divided by that
      factor;
    - clipping guard: on an integer image that reaches its limits, patches whose mean is within
      :data:`CLIP_MARGIN` σ of 0 or the maximum are left out of the selection.

    Args:
        image: Grey (H, W) or RGB (H, W, 3) image, uint8 or float on the 0–255 scale.
        second: Unused (single-image estimator); accepted for the common signature.
        channel: ``"grey"``, ``"red"``, ``"green"`` or ``"blue"``.

    Returns:
        The estimate; ``patches`` is the number of patches of the last covariance.

    Raises:
        ImageError: A bad image or channel, or an image smaller than 6 × 6 px.
    """
    del second
    img = to_channel(image, channel)
    d = PATCH_SIZE
    n = d * d
    check_size(img, d, EstimatorName.LIU2013)
    stride = grid_stride(img.shape, d, MAX_PATCHES)
    patches = patch_matrix(img, d, stride)
    xi = _texture_strength(img, d, stride)
    trace = 2.0 * 2.0 * d * (d - 1)  # tr(D_hᵀD_h) + tr(D_vᵀD_v) for forward differences
    tau_per_sigma2 = _gamma_ppf(CONFIDENCE, n / 2.0, 2.0 * trace / n)
    sums = _Gram(patches)
    fewest = MIN_PATCHES_PER_DIM * n

    top = _clip_limit(as_image(image))
    means = None
    if top is not None:  # each patch's mean, from the image (as patches.mean(axis=1))
        means = window_sums(img, d, d, _grid(img.shape, d, stride), stride).reshape(-1) / n

    def sigma2_of(selected: NDArray[np.bool_] | None) -> tuple[float, int]:
        m = patches.shape[0] if selected is None else int(np.count_nonzero(selected))
        return sums.lambda_min(selected) / (1.0 - np.sqrt(n / m)) ** 2, m

    sigma2, used = sigma2_of(None)
    for _ in range(ITERATIONS):
        selected = xi < sigma2 * tau_per_sigma2
        if means is not None and top is not None:
            margin = CLIP_MARGIN * np.sqrt(sigma2)
            unclipped = selected & (means >= margin) & (means <= top - margin)
            if np.count_nonzero(unclipped) > fewest:
                selected = unclipped
        if np.count_nonzero(selected) <= fewest:
            break
        new, used = sigma2_of(selected)
        done = abs(new - sigma2) <= TOLERANCE * max(sigma2, 1e-12)
        sigma2 = new
        if done:
            break
    return NoiseEstimate(float(np.sqrt(sigma2)), EstimatorName.LIU2013, channel, used)
