"""The orientation factor of the GP policies' product kernel over a pose grid.

Over poses the policies see pose coordinates (C, w · a) (:meth:`etsearch.robot.node_grid.
NodeGrid.coordinates`): the optical centre C [m] and the optical axis a, a unit vector, scaled
by the pose distance's weight w [m/rad]. The Gaussian-process policies (``gp_ei``, ``safe_bo``)
keep their kernel over the positions and multiply it by a correlation over the axes,

    k((C, a), (C', a')) = k_C(‖C − C'‖) · exp(−‖a − a'‖² / (2 ℓ_a²)),

a squared exponential in the chord ‖a − a'‖ = 2 sin(Δθ/2) (positive definite on the sphere,
which the same form in the angle Δθ itself is not). ℓ_a = :data:`ANGLE_LENGTH_RAD`, half the
frame's smaller angle of view (55.35° / 2): two views turned further apart than that share
less than half of the frame, so what one saw says little about the other. It is fixed from the
camera, not fitted. Without poses (three coordinates) the factor is 1 and the kernels are the
policies' own.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.distance import cdist

__all__ = ["ANGLE_LENGTH_RAD", "angle_correlation", "split_coordinates"]

FloatArray = NDArray[np.float64]

#: ℓ_a of the orientation factor, in [rad]: half the Zed 2's 55.35° vertical angle of view.
ANGLE_LENGTH_RAD = math.radians(55.35 / 2.0)


def split_coordinates(coordinates: FloatArray) -> tuple[FloatArray, FloatArray | None]:
    """(positions (n, 3) [m], unit optical axes (n, 3) or None) of the policies' coordinates."""
    c = np.asarray(coordinates, dtype=float)
    if c.shape[1] == 3:
        return c, None
    axes = c[:, 3:6]
    norm = np.linalg.norm(axes, axis=1, keepdims=True)
    return c[:, :3], axes / np.where(norm > 0.0, norm, 1.0)


def angle_correlation(
    axes: FloatArray | None,
    nodes: list[int],
    targets: FloatArray | None = None,
    length_rad: float = ANGLE_LENGTH_RAD,
) -> FloatArray | float:
    """exp(−‖a − a'‖² / (2 ℓ²)) between ``targets`` (all axes by default) and ``nodes``' axes.

    Args:
        axes: Unit optical axes, shape (n, 3), or None (no poses: the factor is 1).
        nodes: Indices of the nodes, length k.
        targets: Axes to correlate, shape (m, 3); all of ``axes`` by default.
        length_rad: ℓ_a, in [rad].

    Returns:
        Shape (m, k), or the scalar 1.0 without poses.
    """
    if axes is None:
        return 1.0
    pt = axes if targets is None else targets
    d2 = cdist(pt, axes[nodes], "sqeuclidean")
    out: FloatArray = np.exp(-0.5 * d2 / length_rad**2)
    return out
