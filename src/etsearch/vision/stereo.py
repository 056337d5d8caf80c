"""Stereo triangulation of the marker with the Zed 2's intrinsics and baseline (Table A3).

The rig is the ideal, rectified pinhole pair of the paper's camera: both eyes have the focal
length f = 2.8 mm on a 5.23 × 2.94 mm sensor, the principal point at the frame's centre, and the
right eye sits b = 120 mm along the left eye's x axis. Camera frame (OpenCV's): x to the image
right, y down, z along the optical axis, origin at the left eye's optical centre, in [m].

Projection matrices P_left = K [I | 0], P_right = K [I | −b eₓ]; the point comes from
``cv2.triangulatePoints`` (linear DLT). The depth resolution of the rig is z² / (f_px · b) metres
per pixel of disparity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.errors import ArgumentError

__all__ = ["StereoRig"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StereoRig:
    """An ideal rectified stereo pair.

    Attributes:
        fx, fy: Focal lengths in [px].
        cx, cy: Principal point (column, row) in [px] (pixel centres at half-integers).
        baseline_m: Distance between the eyes' optical centres, along x, in [m].
        width, height: Frame size in [px].
    """

    fx: float
    fy: float
    cx: float
    cy: float
    baseline_m: float
    width: int
    height: int

    def __post_init__(self) -> None:
        if not (self.fx > 0.0 and self.fy > 0.0 and self.baseline_m > 0.0):
            raise ArgumentError("fx, fy and baseline_m of a stereo rig must be > 0")
        if self.width < 1 or self.height < 1:
            raise ArgumentError(f"the frame size {self.width}x{self.height} must be positive")

    @classmethod
    def from_sensor(
        cls,
        *,
        focal_length_m: float,
        sensor_width_m: float,
        sensor_height_m: float,
        resolution: tuple[int, int],
        baseline_m: float,
    ) -> StereoRig:
        """The rig of a lens and sensor (Table A3: 2.8 mm, 5.23 × 2.94 mm, 120 mm).

        Args:
            focal_length_m: f in [m].
            sensor_width_m: Sensor width in [m].
            sensor_height_m: Sensor height in [m].
            resolution: (width, height) in [px].
            baseline_m: b in [m].
        """
        w, h = int(resolution[0]), int(resolution[1])
        return cls(
            fx=focal_length_m * w / sensor_width_m,
            fy=focal_length_m * h / sensor_height_m,
            cx=w / 2.0,
            cy=h / 2.0,
            baseline_m=baseline_m,
            width=w,
            height=h,
        )

    @property
    def K(self) -> FloatArray:
        """The intrinsic matrix, shape (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def projections(self) -> tuple[FloatArray, FloatArray]:
        """P_left and P_right, each shape (3, 4)."""
        left = self.K @ np.hstack([np.eye(3), np.zeros((3, 1))])
        right = self.K @ np.hstack([np.eye(3), np.array([[-self.baseline_m], [0.0], [0.0]])])
        return left, right

    def project(self, points: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Image points of camera-frame points (n, 3) [m] in both eyes: two arrays (n, 2) [px]."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        out = []
        for p in self.projections():
            hom = np.hstack([pts, np.ones((pts.shape[0], 1))]) @ p.T
            out.append(hom[:, :2] / hom[:, 2:3])
        return out[0], out[1]

    def triangulate(self, left: ArrayLike, right: ArrayLike) -> FloatArray:
        """The camera-frame points seen at ``left`` and ``right`` image points.

        Args:
            left: (u, v) in the left eye in [px], shape (2,) or (n, 2).
            right: (u, v) in the right eye, same shape.

        Returns:
            Points in the left eye's camera frame, shape (3,) or (n, 3), in [m].
        """
        import cv2

        a = np.asarray(left, dtype=float)
        b = np.asarray(right, dtype=float)
        single = a.ndim == 1
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        if a.shape != b.shape or a.shape[1] != 2:
            raise ArgumentError(f"image points must both be (n, 2); got {a.shape} and {b.shape}")
        p_left, p_right = self.projections()
        hom = cv2.triangulatePoints(p_left, p_right, a.T.copy(), b.T.copy())
        pts = (hom[:3] / hom[3]).T
        return pts[0] if single else pts

    def depth_resolution(self, depth_m: float) -> float:
        """z² / (f_px · b): depth change per pixel of disparity at depth z, in [m/px]."""
        return float(depth_m) ** 2 / (self.fx * self.baseline_m)
