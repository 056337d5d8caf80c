"""How the view direction scales a node's noise in the analytic world: the pose terms.

A noise field σ(p) (:mod:`etsearch.vision.fields`) gives what the camera sees at a position
looking straight down, the paper's view. The analytic world of a pose grid multiplies it by

    F(C, o) = T(C, o) / T(C, down),    T = g(x, y)^(−1/2) · (z / z_down)^k

with, for the marker seen from the optical centre C in the camera frame of orientation o
(x = X/Z, y = Y/Z its normalised image position, z = Z its depth along the optical axis):

* **edge term** g^(−1/2): the lens's relative illumination g at the marker's image
  (:meth:`etsearch.vision.lens_model.Vignetting.gain`, the scenario's ``lens`` vignetting). Under
  shot noise the relative noise of the marker's pixels grows as 1/√(light), so a marker near the
  frame's edge, where the cos⁴ fall-off darkens it, is seen noisier. Looking down, the paper's
  marker sits about 41° off the axis, near the 43° edge of the frame's width.
* **depth term** (z / z_down)^k: how the error of the triangulated marker grows with its depth
  z along the optical axis at a fixed range r (z = r cos φ', φ' the marker's angle off the
  axis; ``noise.view_depth_exponent``). Stereo depth resolution is z² / (f b) per pixel of
  disparity on the axis, but off the axis the rays' geometry changes too, and the exponent is
  set by measurement, not by that formula.

**Calibration.** In the MuJoCo cell (``paper_pose`` with no frame margin, 30 positions where all
four orientations are poses, 48 captures each) the marker's precision relative to ``down`` was
0.96 ± 0.11 (``tilt_10``), 0.99 ± 0.12 (``tilt_20``) and 0.97 ± 0.11 (``look_at``), mean ± sd over
the positions; the range r explains the precision (correlation 0.86 for every orientation) and
the frame's σ̂ did not change (ratio 1.000 ± 0.002). With the cos⁴ fall-off at strength s the
edge term is cos^(−2s) φ', so F = cos^(k − 2s) φ' / cos^(k − 2s) φ'_down: k = 2s, 1 for the
default s = 0.5, makes F = 1 at every pose, which is what was measured; k = 0 would predict
0.88, 0.81 and 0.75, and k = 2 1.14, 1.24 and 1.33 (the mean over the same 30 positions), both
outside the measured spread of the means (about ± 0.02). :data:`DEFAULT_DEPTH_EXPONENT` is 1.
So in the analytic world a position's orientation changes N only through the frame check (a
pose whose marker images too near the edge is no node at all).

F is 1 for ``down``, so a grid of ``down`` alone sees the field unchanged. The MuJoCo world does
not use it: it renders each pose. Lengths in [m].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.vision.lens_model import Vignetting

__all__ = ["DEFAULT_DEPTH_EXPONENT", "marker_in_camera", "view_factor"]

FloatArray = NDArray[np.float64]

#: k of the depth term, from the calibration of the module docstring.
DEFAULT_DEPTH_EXPONENT = 1.0


def marker_in_camera(
    optical_centres: ArrayLike, rotations: ArrayLike, marker: ArrayLike
) -> FloatArray:
    """The marker in each camera frame (axis, right, down), shape (n, 3), in [m].

    Args:
        optical_centres: C, shape (n, 3), in [m].
        rotations: Flange rotations, shape (n, 3, 3), columns (optical axis, baseline, down).
        marker: M, shape (3,), in [m].
    """
    c = np.atleast_2d(np.asarray(optical_centres, dtype=float))
    r = np.asarray(rotations, dtype=float).reshape(c.shape[0], 3, 3)
    rel = np.asarray(marker, dtype=float)[None, :] - c
    out: FloatArray = np.einsum("nij,ni->nj", r, rel)
    return out


def _term(
    cam: FloatArray, vignetting: Vignetting | None, depth: FloatArray, k: float
) -> FloatArray:
    z = cam[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = cam[:, 1] / z, cam[:, 2] / z
        edge = np.ones_like(z) if vignetting is None else vignetting.gain(x, y) ** -0.5
        out: FloatArray = np.where(z > 0.0, edge * (z / depth) ** k, np.inf)
    return out


def view_factor(
    optical_centres: ArrayLike,
    rotations: ArrayLike,
    down_rotation: ArrayLike,
    marker: ArrayLike,
    vignetting: Vignetting | None,
    depth_exponent: float = DEFAULT_DEPTH_EXPONENT,
) -> FloatArray:
    """F(C, o) of the module docstring at each pose, shape (n,) (inf where M is behind).

    Args:
        optical_centres: C, shape (n, 3), in [m].
        rotations: Each pose's flange rotation, shape (n, 3, 3).
        down_rotation: The paper's looking-down rotation, shape (3, 3).
        marker: M, shape (3,), in [m].
        vignetting: The lens's fall-off; None leaves the edge term out.
        depth_exponent: k >= 0.
    """
    c = np.atleast_2d(np.asarray(optical_centres, dtype=float))
    down = np.broadcast_to(np.asarray(down_rotation, dtype=float), (c.shape[0], 3, 3))
    cam_down = marker_in_camera(c, down, marker)
    depth_down = cam_down[:, 0]
    pose = _term(marker_in_camera(c, rotations, marker), vignetting, depth_down, depth_exponent)
    ref = _term(cam_down, vignetting, depth_down, depth_exponent)
    out: FloatArray = pose / ref
    return out
